"""Run pymoo's NSGA-II (several objectives) or GA (one) on a `sim.problem.Problem`.

The loop is stepped by hand so each generation can be reported (frames, progress bars) and
interrupted. Maximised objectives are negated for pymoo and reported back in natural sense.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.core.population import Population
from pymoo.core.problem import Problem as PymooProblem

from optim.archive import ParetoArchive
from optim.local import ArchiveNeighbours
from optim.operators import (
    KOnesCrossover,
    KOnesMutation,
    KOnesSampling,
    RangeOnesCrossover,
    RangeOnesMutation,
    RangeOnesSampling,
    random_k_ones,
)
from optim.result import GAResult
from sim.core.problem import Problem

# A moved finger steps locally (within 3 places) 7 times in 10, and 3 mutations in 10 move a
# second one (3 in 10 of those a third, ...): the constraints cut the feasible set into pieces
# that no single move connects (18 pieces on the rectangle with the lecture's constraints, the
# low-angle end of the front only in small ones). Measured on 16 random polygons, 8 seeds:
# without the second move the worst HV ratio was 0.91 (three fingers) and 0.97 (four).
K_ONES_MUTATION = {"local": 0.7, "again": 0.3}
# With several objectives on k ones, the first generation is INITIAL_WIDTH x the population of
# distinct random placements (a front's piece three coordinated moves from the rest is then
# sampled at the start; 9 x the population more evaluations, 4.5 % at 100 x 200), and then 1
# offspring in 10 is a move of an archive member (optim.local). On the 11 grasp problems of
# tools.bench.grasp_exact, each with the lecture's constraints and cosim's, seeds 1 to 10
# (220 runs): runs under 0.99 of the exact hypervolume 8 -> 4 (local search) -> 1 (and the wide
# start), the worst 0.9126 -> 0.9126 -> 0.9870, the mean 0.9973 -> 0.9974 -> 0.9990.
LOCAL_SHARE = 0.1
INITIAL_WIDTH = 10


class _Adapter(PymooProblem):
    """pymoo view of a cosim Problem: minimise everything, count evaluations, and (several
    objectives) keep every non-dominated feasible evaluation in an archive."""

    def __init__(self, problem: Problem, archive: bool = False):
        self.inner = problem
        self.sign = np.array([-1.0 if o.sense == "max" else 1.0 for o in problem.objectives])
        self.n_evals = 0
        self.n_con = len(problem.constraints)
        bits = problem.k_ones or problem.ones_range
        kwargs: dict[str, Any] = {"vtype": bool} if bits else {}
        super().__init__(
            n_var=problem.n_var,
            n_obj=len(problem.objectives),
            n_ieq_constr=self.n_con,
            xl=problem.xl if problem.xl is not None else 0,
            xu=problem.xu if problem.xu is not None else 1,
            **kwargs,
        )
        self.archive = (
            ParetoArchive(
                (problem.n_var,), len(problem.objectives), self.n_con, dtype=bool if bits else float
            )
            if archive
            else None
        )

    def _evaluate(self, X, out, *args, **kwargs):
        X = np.asarray(X)
        ev = self.inner.evaluate(X)
        self.n_evals += len(X)
        F = ev.F * self.sign
        G = ev.G if self.n_con else np.zeros((len(X), 0))
        out["F"] = F
        if self.n_con:
            out["G"] = G
        if self.archive is not None:
            ok = ev.feasible
            self.archive.add(X[ok], F[ok], G[ok])


@dataclass(frozen=True)
class GenerationReport:
    """What one generation gives to the outside: the current best set in natural units."""

    generation: int
    n_evals: int
    X: np.ndarray
    F: np.ndarray
    feasible: np.ndarray
    cv_min: float


def run_ga(
    problem: Problem,
    *,
    population: int,
    generations: int,
    seed: int,
    on_generation: Callable[[GenerationReport], None] | None = None,
    archive: bool = True,
) -> GAResult:
    """Optimise `problem`; calls `on_generation` after each generation. With several
    objectives (and `archive`), the reported set is the non-dominated feasible set of every
    evaluation so far, not only of the current population."""
    adapter = _Adapter(problem, archive=archive and len(problem.objectives) > 1)
    ops: dict[str, Any] = {}
    if problem.k_ones:
        k = problem.k_ones
        ops = {
            "sampling": KOnesSampling(k),
            "crossover": KOnesCrossover(k),
            "mutation": KOnesMutation(**K_ONES_MUTATION),
        }
    elif problem.ones_range:
        lo, hi = problem.ones_range
        ops = {
            "sampling": RangeOnesSampling(lo, hi),
            "crossover": RangeOnesCrossover(lo, hi),
            "mutation": RangeOnesMutation(lo, hi),
        }
    if len(problem.objectives) > 1:
        algorithm = NSGA2(pop_size=population, eliminate_duplicates=True, **ops)
    else:
        algorithm = GA(pop_size=population, eliminate_duplicates=True, **ops)
    algorithm.setup(adapter, termination=("n_gen", generations), seed=seed, verbose=False)
    local = round(LOCAL_SHARE * population)
    searched = problem.k_ones and adapter.archive is not None and local > 0
    neighbours = ArchiveNeighbours() if searched else None
    generation = 0
    while algorithm.has_next():
        infills = algorithm.infill()
        if infills is None:  # pymoo's algorithms always give infills; kept for its contract
            algorithm.advance()
        else:
            if neighbours is not None and generation == 0 and INITIAL_WIDTH > 1:
                infills = _wide_start(problem, population, algorithm.random_state)
                neighbours.saw(infills.get("X"))
            elif neighbours is not None:
                infills = _with_neighbours(infills, neighbours, local, adapter.archive, generation)
            algorithm.evaluator.eval(adapter, infills, algorithm=algorithm)
            algorithm.advance(infills=infills)
        generation += 1
        if on_generation is not None:
            on_generation(_report(algorithm, adapter, generation))
    return _final(algorithm, adapter, generation)


def _wide_start(problem: Problem, population: int, rng: np.random.Generator) -> Population:
    """INITIAL_WIDTH x `population` distinct random placements as the first generation
    (NSGA-II keeps them all, ranked, until the next survival picks `population`)."""
    assert problem.k_ones
    X = random_k_ones(INITIAL_WIDTH * population, problem.n_var, problem.k_ones, rng)
    _, first = np.unique(X, axis=0, return_index=True)
    return Population.new("X", X[np.sort(first)])


def _with_neighbours(
    infills: Population,
    neighbours: ArchiveNeighbours,
    count: int,
    archive: ParetoArchive,
    generation: int,
) -> Population:
    """The last offspring replaced by up to `count` fresh archive neighbours (not in the
    initial sampling: the archive is empty then), none equal to an offspring."""
    X = np.asarray(infills.get("X"), dtype=bool)
    if generation > 0:
        moves = neighbours.take(min(count, len(X)), archive.rows, X, archive.F_min)
        if len(moves):
            X = np.concatenate([X[: len(X) - len(moves)], moves])
            infills = Population.new("X", X)
    neighbours.saw(X)
    return infills


def _opt_arrays(algorithm, adapter: _Adapter) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if adapter.archive is not None and len(adapter.archive):
        a = adapter.archive
        return a.rows.copy(), a.F_min * adapter.sign, a.G.copy()
    opt = algorithm.opt
    X = np.asarray(opt.get("X"))
    F = np.asarray(opt.get("F"), dtype=float) * adapter.sign
    G = np.asarray(opt.get("G"), dtype=float) if adapter.n_ieq_constr else np.zeros((len(X), 0))
    return X, F, G


def _report(algorithm, adapter: _Adapter, generation: int) -> GenerationReport:
    X, F, G = _opt_arrays(algorithm, adapter)
    feasible = np.all(G <= 0, axis=1) if G.size else np.ones(len(X), bool)
    cv = np.maximum(G, 0).sum(axis=1) if G.size else np.zeros(len(X))
    return GenerationReport(
        generation=generation,
        n_evals=adapter.n_evals,
        X=X,
        F=F,
        feasible=feasible,
        cv_min=float(cv.min()) if len(cv) else 0.0,
    )


def _final(algorithm, adapter: _Adapter, generations: int) -> GAResult:
    X, F, G = _opt_arrays(algorithm, adapter)
    feasible = np.all(G <= 0, axis=1) if G.size else np.ones(len(X), bool)
    # deterministic order: feasible first, then by first objective (best first), then bits
    key_first = F[:, 0] * adapter.sign[0]
    order = np.lexsort((key_first, ~feasible))
    return GAResult(
        X=X[order],
        F=F[order],
        G=G[order],
        feasible=feasible[order],
        n_evals=adapter.n_evals,
        generations=generations,
    )


def evaluate_seeds(problem: Problem, X: np.ndarray) -> GAResult:
    """Given decisions (a kind's `Problem.warm_start`) as a GA result of zero generations:
    evaluated once, in the GA's final order (feasible first, then the first objective)."""
    X = np.atleast_2d(np.asarray(X, float))
    if problem.xl is not None and problem.xu is not None:
        X = np.clip(X, problem.xl, problem.xu)
    ev = problem.evaluate(X)
    G = ev.G if ev.G.size else np.zeros((len(X), 0))
    feasible = ev.feasible
    sign = -1.0 if problem.objectives[0].sense == "max" else 1.0
    order = np.lexsort((sign * ev.F[:, 0], ~feasible))
    return GAResult(
        X=X[order],
        F=np.asarray(ev.F, float)[order],
        G=G[order],
        feasible=feasible[order],
        n_evals=len(X),
        generations=0,
    )
