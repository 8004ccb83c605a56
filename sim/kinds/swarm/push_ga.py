"""Which robots push: a small pymoo GA over a bit string of active robots (lecture 20).

Maximise f = D . (F_1 + ... + F_n) over the active robots, D the unit vector from the object to
the goal and F_i the unit inward normal at robot i's place (world frame), subject to the net
moment of the active forces about the centre of gravity staying within `moment_tol` (times the
object's size) of a target moment (0: the object translates rather than spins; towards the
goal heading when one is set) and at least one robot active. At the goal position (D = 0, only
the heading left) the net force is bounded too, so the robots turn the object in place.
The GA is seeded per decision from the scenario seed, so a run is reproducible.

Kept inside `sim` on purpose: it is part of the robots' behaviour in the simulation, and `sim`
must not import `optim`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.problem import Problem as PymooProblem
from pymoo.operators.crossover.pntx import TwoPointCrossover
from pymoo.operators.mutation.bitflip import BitflipMutation
from pymoo.operators.sampling.rnd import BinaryRandomSampling
from pymoo.optimize import minimize


@dataclass(frozen=True)
class ActiveSet:
    active: np.ndarray  # (n,) bool
    gain: float  # D . sum F of the active robots
    moment: float  # |sum M| / scale
    feasible: bool


class _ActiveSetProblem(PymooProblem):
    def __init__(
        self,
        D: np.ndarray,
        F: np.ndarray,
        M: np.ndarray,
        moment_tol: float,
        moment_target: float,
        max_force: float | None,
    ):
        self.gain = F @ D  # (n,)
        self.F = F
        self.M = M
        self.tol = moment_tol
        self.target = moment_target
        self.max_force = max_force
        super().__init__(n_var=len(F), n_obj=1, n_ieq_constr=3, xl=0, xu=1, vtype=bool)

    def _evaluate(self, X, out, *args, **kwargs):
        X = np.asarray(X, dtype=float)
        # a hair per active robot: of equal pushes, the one with fewer robots (less energy)
        out["F"] = -(X @ self.gain - 1e-3 * X.sum(axis=1))[:, None]
        force = (
            np.linalg.norm(X @ self.F, axis=1) - self.max_force
            if self.max_force is not None
            else np.full(len(X), -1.0)
        )
        out["G"] = np.column_stack(
            [np.abs(X @ self.M - self.target) - self.tol, 0.5 - X.sum(axis=1), force]
        )


def evaluate_sets(
    X: np.ndarray, D: np.ndarray, F: np.ndarray, M: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Gain and |net moment| of active sets X (pop, n) (for tests and reporting)."""
    X = np.asarray(X, dtype=float)
    return X @ (F @ D), np.abs(X @ M)


def choose_active(
    D: np.ndarray,
    F: np.ndarray,
    M: np.ndarray,
    moment_tol: float,
    *,
    population: int,
    generations: int,
    seed: int,
    moment_target: float = 0.0,
    max_force: float | None = None,
) -> ActiveSet:
    """Run the GA; D (2,), F (n, 2) unit pushing directions, M (n,) moments / scale."""
    problem = _ActiveSetProblem(
        np.asarray(D, float),
        np.asarray(F, float),
        np.asarray(M),
        moment_tol,
        moment_target,
        max_force,
    )
    algorithm = GA(
        pop_size=population,
        sampling=BinaryRandomSampling(),
        crossover=TwoPointCrossover(),
        mutation=BitflipMutation(),
        eliminate_duplicates=False,  # with n = 4 bits there are only 16 strings
    )
    res = minimize(problem, algorithm, ("n_gen", generations), seed=seed, verbose=False)
    if res.X is None:  # nothing feasible found: report the least violating individual
        pop = res.pop
        cv = pop.get("CV")[:, 0]
        x = np.asarray(pop.get("X")[int(np.argmin(cv))], dtype=bool)
        feasible = False
    else:
        x = np.asarray(res.X, dtype=bool).reshape(-1)
        feasible = True
    gain, moment = evaluate_sets(x[None], D, F, M)
    return ActiveSet(active=x, gain=float(gain[0]), moment=float(moment[0]), feasible=feasible)
