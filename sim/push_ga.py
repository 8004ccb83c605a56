"""Which robots push: a small pymoo GA over a bit string of active robots (lecture 20).

Maximise f = D . (F_1 + ... + F_n) over the active robots, D the unit vector from the object to
the goal and F_i the unit inward normal at robot i's place (world frame), subject to the net
moment of the active forces about the centre of gravity staying within `moment_tol` times the
object's size (so the object translates rather than spins) and at least one robot active.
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
    def __init__(self, D: np.ndarray, F: np.ndarray, M: np.ndarray, moment_tol: float):
        self.gain = F @ D  # (n,)
        self.M = M
        self.tol = moment_tol
        super().__init__(n_var=len(F), n_obj=1, n_ieq_constr=2, xl=0, xu=1, vtype=bool)

    def _evaluate(self, X, out, *args, **kwargs):
        X = np.asarray(X, dtype=float)
        # a hair per active robot: of equal pushes, the one with fewer robots (less energy)
        out["F"] = -(X @ self.gain - 1e-3 * X.sum(axis=1))[:, None]
        out["G"] = np.column_stack([np.abs(X @ self.M) - self.tol, 0.5 - X.sum(axis=1)])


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
) -> ActiveSet:
    """Run the GA; D (2,), F (n, 2) unit pushing directions, M (n,) moments / scale."""
    problem = _ActiveSetProblem(
        np.asarray(D, float), np.asarray(F, float), np.asarray(M), moment_tol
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
