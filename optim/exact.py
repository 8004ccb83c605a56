"""Exact Pareto set of a k-of-n bit-string Problem by enumerating every subset.

When C(n, k) is small (four fingers on 64 candidates: 635,376 subsets), every placement can be
judged with the Problem's own vectorised `evaluate`, chunk by chunk, and the non-dominated
feasible set kept: the true front, as a solver in its own right and as the yardstick of the GA.
Subsets are generated in lexicographic order by `itertools.combinations` fed to `np.fromiter`
a chunk at a time (0.06 s for all 635,376 four-subsets of 64), so no Python runs per
subset; the time goes into `evaluate`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from optim.archive import non_dominated
from optim.result import GAResult
from sim.core.problem import Problem

Optimiser = Literal["ga", "exact", "auto"]
CHUNK = 4096  # rows per evaluate call: large enough to vectorise, small enough for the cache


def subset_count(problem: Problem) -> int | None:
    """C(n, k) for a k-of-n bit-string Problem, None for any other decision type."""
    if not problem.k_ones:
        return None
    return math.comb(problem.n_var, problem.k_ones)


def choose_optimiser(problem: Problem, optimiser: Optimiser, limit: int) -> Literal["ga", "exact"]:
    """Which optimiser runs: `auto` is exact when the Problem is k-of-n with C(n, k) <= limit,
    else the GA; an explicit `exact` that cannot be done is an error (ValueError) rather than
    a silent GA."""
    count = subset_count(problem)
    fits = count is not None and count <= limit
    if optimiser == "ga":
        return "ga"
    if optimiser == "auto":
        return "exact" if fits else "ga"
    if count is None:
        raise ValueError("optimiser 'exact' needs a decision of exactly k ones out of n")
    if not fits:
        raise ValueError(
            f"optimiser 'exact' would evaluate C({problem.n_var}, {problem.k_ones}) = "
            f"{count:,} subsets, more than exact_limit = {limit:,}"
        )
    return "exact"


def combinations_chunks(n: int, k: int, chunk: int = CHUNK):
    """Every k-subset of range(n) in lexicographic order, as (rows <= chunk, k) index arrays."""
    it = itertools.combinations(range(n), k)
    while True:
        flat = np.fromiter(
            itertools.chain.from_iterable(itertools.islice(it, chunk)), dtype=np.intp
        )
        if flat.size == 0:
            return
        yield flat.reshape(-1, k)


def _min_form(problem: Problem, F: np.ndarray) -> np.ndarray:
    sign = np.array([-1.0 if o.sense == "max" else 1.0 for o in problem.objectives])
    return F * sign


def solve_exact(
    problem: Problem,
    *,
    limit: int | None = None,
    chunk: int = CHUNK,
    on_progress: Callable[[int, int], None] | None = None,
) -> GAResult:
    """The exact Pareto set (best set for one objective) of a k-of-n Problem.

    Shaped and ordered like `optim.ga.run_ga`'s result: feasible first, then best first by the
    first objective, ties in lexicographic order of the chosen indices; objectives in their
    natural senses. Every Pareto-optimal subset is kept, also those sharing an objective
    vector (mirror-image grasps). When no subset is feasible, the least violating ones
    (smallest summed violation) stand in, as the GA would report them. `on_progress(done,
    total)` is called after each chunk; `generations` is 0.
    """
    total = subset_count(problem)
    if total is None:
        raise ValueError("exact enumeration needs a decision of exactly k ones out of n")
    if limit is not None and total > limit:
        raise ValueError(f"C({problem.n_var}, {problem.k_ones}) = {total:,} exceeds {limit:,}")
    n, k = problem.n_var, problem.k_ones
    n_con = len(problem.constraints)
    n_obj = len(problem.objectives)
    # the running set: subset indices, objectives, constraints; feasible or (while none is)
    # least violating
    keep_idx = np.zeros((0, k), dtype=np.intp)
    keep_F = np.zeros((0, n_obj))
    keep_G = np.zeros((0, n_con))
    any_feasible = False
    best_cv = np.inf
    done = 0
    rows = np.arange(chunk)
    for idx in combinations_chunks(n, k, chunk):
        m = len(idx)
        X = np.zeros((m, n), dtype=bool)
        X[rows[:m, None], idx] = True
        ev = problem.evaluate(X)
        F = np.asarray(ev.F, dtype=float)
        G = np.asarray(ev.G, dtype=float).reshape(m, n_con)
        feasible = ev.feasible
        done += m
        if feasible.any():
            if not any_feasible:  # the first feasible subsets replace the least violating
                keep_idx, keep_F, keep_G = keep_idx[:0], keep_F[:0], keep_G[:0]
                any_feasible = True
            cand = np.flatnonzero(feasible)
        elif not any_feasible:
            cv = np.maximum(G, 0.0).sum(axis=1)
            low = cv.min()
            if low > best_cv:
                cand = np.zeros(0, dtype=int)
            else:
                if low < best_cv:
                    keep_idx, keep_F, keep_G = keep_idx[:0], keep_F[:0], keep_G[:0]
                    best_cv = low
                cand = np.flatnonzero(cv == low)
        else:
            cand = np.zeros(0, dtype=int)
        if len(cand):
            # chunk's own front first (small), then merged with the running one; the running
            # set stays in enumeration order, so ties keep lexicographic order
            cand = cand[non_dominated(_min_form(problem, F[cand]))]
            keep_idx = np.concatenate([keep_idx, idx[cand]])
            keep_F = np.concatenate([keep_F, F[cand]])
            keep_G = np.concatenate([keep_G, G[cand]])
            nd = non_dominated(_min_form(problem, keep_F))
            keep_idx, keep_F, keep_G = keep_idx[nd], keep_F[nd], keep_G[nd]
        if on_progress is not None:
            on_progress(done, total)
    first = keep_F[:, 0] * (-1.0 if problem.objectives[0].sense == "max" else 1.0)
    order = np.argsort(first, kind="stable")
    keep_idx, keep_F, keep_G = keep_idx[order], keep_F[order], keep_G[order]
    X = np.zeros((len(keep_idx), n), dtype=bool)
    X[np.arange(len(keep_idx))[:, None], keep_idx] = True
    return GAResult(
        X=X,
        F=keep_F,
        G=keep_G,
        feasible=np.full(len(X), any_feasible),
        n_evals=done,
        generations=0,
    )


def run_optimiser(
    problem: Problem,
    *,
    optimiser: Optimiser,
    exact_limit: int,
    population: int,
    generations: int,
    seed: int,
    on_generation: Callable | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> tuple[GAResult, Literal["ga", "exact"]]:
    """The result and its stage name for result.json: the exact set when `choose_optimiser`
    says so (`on_progress(done, total)` per chunk), else `optim.ga.run_ga`
    (`on_generation(report)` per generation)."""
    stage = choose_optimiser(problem, optimiser, exact_limit)
    if stage == "exact":
        return solve_exact(problem, limit=exact_limit, on_progress=on_progress), stage
    from optim.ga import run_ga  # pymoo's NSGA-II only when the GA runs

    result = run_ga(
        problem,
        population=population,
        generations=generations,
        seed=seed,
        on_generation=on_generation,
    )
    return result, stage


def solve_exact_of(config: Any) -> GAResult:
    """The exact set of a scenario's problem (its kind's `problem`), e.g. in a child process
    that imports only this module and the kind, not the whole runner."""
    from sim.core import registry

    problem = registry.kind_class(config.kind)(config).problem
    return solve_exact(problem, limit=config.ga.exact_limit)
