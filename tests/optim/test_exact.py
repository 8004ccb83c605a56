"""The exact enumeration finds exactly the Pareto set a brute force finds, one subset at a time
and with a plain dominance check, and says when it is the optimiser to use."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from optim.exact import (
    choose_optimiser,
    combinations_chunks,
    run_optimiser,
    solve_exact,
    subset_count,
)
from sim.core.problem import Evaluation, Objective, Problem
from sim.core.scenario import parse_scenario
from sim.kinds.grasp.problem import GraspProblem

RECTANGLE = (
    "name: t\nkind: grasp\nobject: {shape: rectangle, width: 0.2, height: 0.1}\n"
    "closure: form\nboundary_points: 18\nmin_closure_margin: 0\nfinger_radius: 0.0001\n"
    "min_spacing: 0.02\n"
)
PENTAGON = (
    "name: t\nkind: grasp\nobject: {shape: polygon, vertices: [[-0.09, -0.05], [0.08, -0.06], "
    "[0.11, 0.03], [0.01, 0.08], [-0.08, 0.05]]}\nclosure: force\nmu: 0.4\nboundary_points: 16\n"
)


class TableProblem(Problem):
    """k of n items; objectives and one constraint are sums of per-item values from a seeded
    table, with ties on purpose (rounded values)."""

    def __init__(self, n: int, k: int, seed: int, infeasible: bool = False):
        rng = np.random.default_rng(seed)
        self.n_var, self.k_ones = n, k
        self.objectives = (Objective("a", "max"), Objective("b", "min"))
        self.constraints = ("budget",)
        self.values = np.round(rng.uniform(0, 1, (n, 2)), 1)
        self.cost = rng.uniform(0, 1, n)
        self.budget = -1.0 if infeasible else 0.6 * k

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = np.asarray(X, dtype=float)
        return Evaluation(F=X @ self.values, G=(X @ self.cost - self.budget)[:, None])

    def decode(self, x: np.ndarray) -> dict:
        return {}


def brute_force(problem: Problem) -> set[tuple[int, ...]]:
    """Pareto-optimal feasible subsets, one evaluation per subset, dominance by hand."""
    sign = [(-1.0 if o.sense == "max" else 1.0) for o in problem.objectives]
    rows = []
    for combo in itertools.combinations(range(problem.n_var), problem.k_ones):
        x = np.zeros((1, problem.n_var), dtype=bool)
        x[0, list(combo)] = True
        ev = problem.evaluate(x)
        if ev.feasible[0]:
            rows.append((combo, [s * f for s, f in zip(sign, ev.F[0], strict=True)]))

    def dominates(a: list[float], b: list[float]) -> bool:
        return all(x <= y for x, y in zip(a, b, strict=True)) and any(
            x < y for x, y in zip(a, b, strict=True)
        )

    return {c for c, f in rows if not any(dominates(g, f) for _, g in rows)}


def as_sets(result) -> set[tuple[int, ...]]:
    return {tuple(int(i) for i in np.flatnonzero(x)) for x in result.X}


@pytest.mark.parametrize("chunk", [7, 4096])
def test_table_problem_matches_brute_force(chunk: int) -> None:
    problem = TableProblem(12, 3, seed=4)
    got = solve_exact(problem, chunk=chunk)
    assert as_sets(got) == brute_force(problem)
    assert len(got.X) == len(as_sets(got))  # each subset once
    assert got.feasible.all() and got.n_evals == math.comb(12, 3)
    # ordered like the GA's result: best first by the first objective (maximised here)
    assert (np.diff(got.F[:, 0]) <= 0).all()
    np.testing.assert_allclose(got.F, problem.evaluate(got.X).F)


@pytest.mark.slow
@pytest.mark.parametrize("text", [RECTANGLE, PENTAGON], ids=["form", "force"])
def test_grasp_front_matches_brute_force(text: str) -> None:
    problem = GraspProblem(parse_scenario(text, "t.yaml"))
    expected = brute_force(problem)
    assert len(expected) >= 3
    got = solve_exact(problem, chunk=50)  # several chunks merged
    assert as_sets(got) == expected


def test_nothing_feasible_gives_the_least_violating() -> None:
    problem = TableProblem(9, 2, seed=1, infeasible=True)
    got = solve_exact(problem, chunk=5)
    assert not got.feasible.any() and len(got.X) >= 1
    cv_all = [
        float(problem.evaluate(np.isin(np.arange(9), c)[None]).G[0, 0])
        for c in itertools.combinations(range(9), 2)
    ]
    np.testing.assert_allclose(got.G[:, 0], min(cv_all))


def test_combinations_chunks_are_lexicographic_and_complete() -> None:
    rows = np.concatenate(list(combinations_chunks(9, 4, chunk=10)))
    assert [tuple(r) for r in rows] == list(itertools.combinations(range(9), 4))


def test_choose_optimiser() -> None:
    problem = TableProblem(12, 3, seed=0)
    assert subset_count(problem) == 220
    assert choose_optimiser(problem, "auto", 220) == "exact"
    assert choose_optimiser(problem, "auto", 219) == "ga"
    assert choose_optimiser(problem, "ga", 10**6) == "ga"
    assert choose_optimiser(problem, "exact", 220) == "exact"
    with pytest.raises(ValueError, match="exact_limit"):
        choose_optimiser(problem, "exact", 219)
    problem.k_ones = None
    assert choose_optimiser(problem, "auto", 10**6) == "ga"
    with pytest.raises(ValueError, match="k ones"):
        choose_optimiser(problem, "exact", 10**6)


def test_run_optimiser_picks_the_stage() -> None:
    problem = TableProblem(12, 3, seed=4)
    budget = {"population": 10, "generations": 3, "seed": 1}
    res, stage = run_optimiser(problem, optimiser="auto", exact_limit=220, **budget)
    assert stage == "exact" and as_sets(res) == brute_force(problem)
    res, stage = run_optimiser(problem, optimiser="auto", exact_limit=100, **budget)
    assert stage == "ga" and res.generations == 3
