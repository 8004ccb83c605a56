"""`optim/ga.py` on toy problems whose answers are known by hand: the natural senses of the
objectives, the order of the result, the operators each kind of decision vector gets, the
generation reports and the evaluation count."""

from __future__ import annotations

import itertools
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from pymoo.core.population import Population

from optim.ga import INITIAL_WIDTH, GenerationReport, _Adapter, _final, evaluate_seeds, run_ga
from sim.core.problem import Evaluation, Objective, Problem

WEIGHTS = np.array([0.5, 3.0, 1.0, 4.0, 2.0, 0.25, 5.0, 1.5])  # top three: 6, 3, 1
# eight more, lighter than any of the first eight: with "lowest last index" as a second
# objective they are dominated, but 560 triples keep NSGA-II's duplicate elimination quick
LIGHT = np.concatenate([WEIGHTS, np.linspace(0.01, 0.08, 8)])


class PickK(Problem):
    """Choose k of 8 items: maximise the total weight (one objective), optionally also
    minimise the largest index chosen (a second objective, in conflict with the first)."""

    def __init__(self, k: int = 3, two: bool = False, first: str = "max"):
        self.k_ones = k
        self.weights = LIGHT if two else WEIGHTS
        self.n_var = len(self.weights)
        self.first = first
        self.objectives = (Objective("weight", first),) + (
            (Objective("last", "min"),) if two else ()
        )
        self.constraints = ()
        self.rows_seen = 0
        self.calls: list[np.ndarray] = []

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = np.asarray(X, bool)
        self.rows_seen += len(X)
        self.calls.append(X.copy())
        weight = X @ self.weights
        cols = [weight]
        if len(self.objectives) == 2:
            cols.append(np.where(X, np.arange(self.n_var), -1).max(axis=1).astype(float))
        return Evaluation(F=np.column_stack(cols), G=np.zeros((len(X), 0)))

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        return {"chosen": np.flatnonzero(x).tolist()}


class RangePick(PickK):
    """Choose between 2 and 4 items, at most 3 of them (a constraint): maximise the weight
    less 2 per item. Items 6, 3, 1 gain 3, 2, 1 and item 4 gains 0, so the best feasible set
    is {1, 3, 6} (6); {1, 3, 4, 6} ties it but has four items. With `two`, also minimise the
    number of items: the front is {3, 6} (5, 2 items) and {1, 3, 6} (6, 3 items); sets of one
    item or none would join it if the GA left the range."""

    def __init__(self, two: bool = False):
        super().__init__()
        self.k_ones = None
        self.ones_range = (2, 4)
        self.constraints = ("at_most_three",)
        if two:
            self.objectives = (Objective("gain", "max"), Objective("items", "min"))

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = np.asarray(X, bool)
        self.rows_seen += len(X)
        self.calls.append(X.copy())
        count = X.sum(axis=1).astype(float)
        cols = [X @ WEIGHTS - 2.0 * count] + ([count] if len(self.objectives) == 2 else [])
        return Evaluation(F=np.column_stack(cols), G=(count - 3.0)[:, None])


class Bowl(Problem):
    """Real variables in [-1, 2]^2: minimise the squared distance to (0.5, -0.25) subject to
    x0 >= 0.75 (so the optimum is (0.75, -0.25), value 0.0625)."""

    objectives = (Objective("distance2", "min"),)
    constraints = ("x0_at_least",)
    n_var = 2
    xl = np.array([-1.0, -1.0])
    xu = np.array([2.0, 2.0])

    def evaluate(self, X: np.ndarray) -> Evaluation:
        X = np.asarray(X, float)
        F = ((X - [0.5, -0.25]) ** 2).sum(axis=1)[:, None]
        return Evaluation(F=F, G=(0.75 - X[:, 0])[:, None])

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        return {"x": x.tolist()}


# ------------------------------------------------------------------------------- one objective


def test_single_objective_max_finds_the_heaviest_three() -> None:
    problem = PickK()
    res = run_ga(problem, population=20, generations=30, seed=1)
    assert res.F[0, 0] == pytest.approx(5.0 + 4.0 + 3.0)  # reported in natural sense
    assert np.flatnonzero(res.X[0]).tolist() == [1, 3, 6]
    assert res.feasible.all() and res.G.shape == (len(res.X), 0)
    assert (res.X.sum(axis=1) == 3).all()  # the k-ones operators were used
    assert res.generations == 30


@pytest.mark.slow
def test_single_objective_min_finds_the_lightest_three() -> None:
    res = run_ga(PickK(first="min"), population=20, generations=30, seed=1)
    assert res.F[0, 0] == pytest.approx(0.25 + 0.5 + 1.0)
    assert np.flatnonzero(res.X[0]).tolist() == [0, 2, 5]


def test_range_problems_get_the_range_operators_and_constraints_count() -> None:
    problem = RangePick()
    res = run_ga(problem, population=30, generations=40, seed=2)
    counts = res.X.sum(axis=1)
    assert counts.min() >= 2 and counts.max() <= 4
    assert res.feasible[0] and res.G[0, 0] <= 0
    assert np.flatnonzero(res.X[0]).tolist() == [1, 3, 6]
    assert res.F[0, 0] == pytest.approx(12.0 - 6.0)


def test_the_range_operators_keep_every_individual_in_range() -> None:
    problem = RangePick(two=True)
    reports: list[GenerationReport] = []
    res = run_ga(problem, population=30, generations=25, seed=2, on_generation=reports.append)
    evaluated = np.concatenate(problem.calls)
    counts = evaluated.sum(axis=1)
    assert counts.min() >= 2 and counts.max() <= 4  # sampling, crossover and mutation
    assert {(float(f[0]), float(f[1])) for f in res.F} == {(5.0, 2.0), (6.0, 3.0)}
    assert reports[-1].feasible.all() and reports[-1].feasible.dtype == bool
    # the best individual sits on its constraint (G = 0) and counts as feasible
    assert res.G[:, 0].max() == 0.0 and res.feasible.all()


@pytest.mark.slow
@pytest.mark.parametrize("two", [False, True])
def test_no_individual_is_evaluated_twice_in_one_generation(two: bool) -> None:
    """Duplicates are eliminated before evaluation: 40 random triples out of 56 would repeat."""
    problem = PickK(two=two)  # one objective: 56 triples, duplicates certain without elimination
    run_ga(problem, population=40, generations=5, seed=8)
    for X in problem.calls:
        assert len(np.unique(X, axis=0)) == len(X)


def test_run_ga_prints_nothing(capsys) -> None:
    run_ga(PickK(), population=10, generations=3, seed=1)
    run_ga(PickK(two=True), population=10, generations=3, seed=1)
    assert capsys.readouterr() == ("", "")


def test_real_variables_and_a_constraint() -> None:
    res = run_ga(Bowl(), population=40, generations=60, seed=3)
    assert res.feasible[0]
    assert res.X[0, 0] >= 0.75 and res.X[0, 0] == pytest.approx(0.75, abs=0.05)
    assert res.X[0, 1] == pytest.approx(-0.25, abs=0.05)
    assert res.F[0, 0] == pytest.approx(((res.X[0] - [0.5, -0.25]) ** 2).sum())
    assert res.G[0, 0] == pytest.approx(0.75 - res.X[0, 0])


# ------------------------------------------------------------------------------- two objectives


def test_front_in_natural_senses_best_first_by_the_first_objective() -> None:
    problem = PickK(two=True)
    res = run_ga(problem, population=40, generations=40, seed=4)
    assert len(res.X) >= 3
    # reported values are the problem's own, in natural units and senses
    np.testing.assert_allclose(res.F, problem.evaluate(res.X).F)
    # maximised first objective: best (heaviest) first, never increasing
    assert np.all(np.diff(res.F[:, 0]) <= 0)
    # both ends of the front: the heaviest three, and the three lowest indices
    assert res.F[0, 0] == pytest.approx(12.0) and res.F[0, 1] == 6
    assert res.F[-1, 1] == 2 and res.F[-1, 0] == pytest.approx(0.5 + 3.0 + 1.0)
    # non-dominated: along the front the second objective improves as the first gets worse
    assert np.all(np.diff(res.F[:, 1]) < 0)


def test_front_with_a_minimised_first_objective_is_ascending() -> None:
    res = run_ga(PickK(two=True, first="min"), population=40, generations=30, seed=5)
    assert len(res.X) >= 2
    assert np.all(np.diff(res.F[:, 0]) >= 0)


# ------------------------------------------------------------------------------- reports


def test_every_generation_is_reported_in_natural_units() -> None:
    problem = PickK(two=True)
    reports: list[GenerationReport] = []
    res = run_ga(problem, population=16, generations=7, seed=6, on_generation=reports.append)
    assert [r.generation for r in reports] == list(range(1, 8))
    evals = [r.n_evals for r in reports]
    # (duplicates are dropped before evaluation, so a generation may cost fewer than 16; the
    # first of a k-of-n problem with several objectives samples INITIAL_WIDTH times as many)
    assert 16 < evals[0] <= INITIAL_WIDTH * 16
    assert all(0 < b - a <= 16 for a, b in itertools.pairwise(evals))
    assert res.n_evals == evals[-1] == problem.rows_seen
    for r in reports:
        np.testing.assert_allclose(r.F, problem.evaluate(r.X).F)
        assert r.feasible.all() and r.feasible.dtype == bool and r.cv_min == 0.0
    # the best weight found never gets worse
    best = [r.F[:, 0].max() for r in reports]
    assert all(b >= a for a, b in itertools.pairwise(best))
    last = reports[-1]
    assert {tuple(row) for row in last.F} == {tuple(row) for row in res.F}


def test_reports_carry_feasibility_and_the_least_violation() -> None:
    """With a constraint no individual can meet (x0 >= 2.5 on [-1, 2]) nothing is feasible
    and the smallest violation approaches 0.5."""

    class Impossible(Bowl):
        def evaluate(self, X):
            X = np.asarray(X, float)
            ev = super().evaluate(X)
            return Evaluation(F=ev.F, G=(2.5 - X[:, 0])[:, None])

    reports: list[GenerationReport] = []
    res = run_ga(Impossible(), population=20, generations=15, seed=7, on_generation=reports.append)
    assert not res.feasible.any()
    assert all(not r.feasible.any() for r in reports)
    cv = [r.cv_min for r in reports]
    assert all(c >= 0.5 - 1e-12 for c in cv) and cv[-1] == pytest.approx(0.5, abs=0.05)
    assert all(b <= a for a, b in itertools.pairwise(cv))
    assert cv[-1] == pytest.approx(float((2.5 - reports[-1].X[:, 0]).min()))
    assert reports[-1].feasible.dtype == bool


def test_same_seed_same_result_other_seed_other_path() -> None:
    a = run_ga(PickK(two=True), population=12, generations=3, seed=11)
    b = run_ga(PickK(two=True), population=12, generations=3, seed=11)
    assert np.array_equal(a.X, b.X) and np.array_equal(a.F, b.F)
    reports: dict[int, list] = {}
    for seed in (11, 12):
        reports[seed] = []
        run_ga(PickK(), population=12, generations=1, seed=seed, on_generation=reports[seed].append)
    assert not np.array_equal(reports[11][0].X, reports[12][0].X)


# ------------------------------------------------------------------------------- the adapter


def test_adapter_negates_maximised_objectives_for_pymoo() -> None:
    problem = PickK(two=True)
    adapter = _Adapter(problem)
    assert adapter.sign.tolist() == [-1.0, 1.0]
    assert (adapter.n_var, adapter.n_obj, adapter.n_ieq_constr) == (16, 2, 0)
    assert adapter.vtype is bool
    X = np.zeros((2, 16), bool)
    X[0, [1, 3, 6]] = True
    X[1, [0, 1, 2]] = True
    out = adapter.evaluate(X, return_as_dictionary=True)
    np.testing.assert_allclose(out["F"], [[-12.0, 6.0], [-4.5, 2.0]])
    assert adapter.n_evals == 2


def test_adapter_bounds_and_constraints_of_real_problems() -> None:
    adapter = _Adapter(Bowl())
    assert adapter.vtype is not bool and adapter.n_ieq_constr == 1
    np.testing.assert_allclose(adapter.xl, [-1.0, -1.0])
    np.testing.assert_allclose(adapter.xu, [2.0, 2.0])
    out = adapter.evaluate(np.array([[0.5, -0.25], [1.0, 0.0]]), return_as_dictionary=True)
    np.testing.assert_allclose(out["F"], [[0.0], [0.3125]])
    np.testing.assert_allclose(out["G"], [[0.25], [-0.25]])
    bits = _Adapter(PickK())
    assert bits.xl.tolist() == [0] * 8 and bits.xu.tolist() == [1] * 8


# ------------------------------------------------------------------------------- final order


def final_of(F_min: np.ndarray, G: np.ndarray, problem: Problem):
    """`_final` on a given population (a real pymoo Population held where the algorithm
    keeps its optimum), to check the ordering rules on cases a GA run would rarely produce."""
    X = np.arange(len(F_min))[:, None] * np.ones((1, problem.n_var))
    pop = Population.new(X=X, F=F_min, G=G)
    adapter = _Adapter(problem)
    return _final(SimpleNamespace(opt=pop), adapter, generations=5)


def test_final_order_puts_feasible_first_then_best_first() -> None:
    problem = Bowl()  # minimised, one constraint
    F = np.array([[3.0], [1.0], [2.0], [0.5]])
    G = np.array([[0.0], [0.1], [-1.0], [2.0]])  # rows 0 and 2 feasible
    res = final_of(F, G, problem)
    assert res.X[:, 0].tolist() == [2, 0, 3, 1]  # feasible 2.0, 3.0; then 0.5, 1.0
    assert res.feasible.tolist() == [True, True, False, False]
    np.testing.assert_allclose(res.F[:, 0], [2.0, 3.0, 0.5, 1.0])
    np.testing.assert_allclose(res.G[:, 0], [-1.0, 0.0, 2.0, 0.1])
    assert res.generations == 5 and res.n_evals == 0


def test_final_order_of_a_maximised_objective_is_largest_first() -> None:
    problem = PickK()
    F_min = -np.array([[1.0], [7.0], [4.0]])  # pymoo's view of weights 1, 7, 4
    res = final_of(F_min, np.zeros((3, 0)), problem)
    np.testing.assert_allclose(res.F[:, 0], [7.0, 4.0, 1.0])
    assert res.X[:, 0].tolist() == [1, 2, 0]
    assert res.feasible.all()


# ------------------------------------------------------------------------------- warm starts


def test_seeds_are_clipped_evaluated_once_and_ordered_like_a_final_population() -> None:
    """`evaluate_seeds` (a kind's warm start): inside the bounds, feasible first, then best
    first; zero generations, one evaluation per seed."""
    seeds = np.array([[1.0, 0.0], [0.0, -0.25], [3.0, -0.25], [0.8, -0.25]])
    res = evaluate_seeds(Bowl(), seeds)
    # (3, -0.25) is clipped to (2, -0.25); (0, -0.25) breaks x0 >= 0.75
    np.testing.assert_allclose(res.X, [[0.8, -0.25], [1.0, 0.0], [2.0, -0.25], [0.0, -0.25]])
    assert res.feasible.tolist() == [True, True, True, False]
    np.testing.assert_allclose(res.F[:, 0], [0.09, 0.3125, 2.25, 0.25])
    np.testing.assert_allclose(res.G[:, 0], [-0.05, -0.25, -1.25, 0.75])
    assert res.n_evals == 4 and res.generations == 0


def test_one_seed_and_a_maximised_objective_without_constraints() -> None:
    problem = PickK()
    one = evaluate_seeds(problem, np.eye(8)[6])  # a 1-D decision: item 6 alone
    assert one.X.shape == (1, 8) and one.F[0, 0] == 5.0 and one.G.shape == (1, 0)
    sets = np.zeros((3, 8))
    sets[0, [0, 1]] = sets[1, [6, 3]] = sets[2, [1, 2]] = 1
    res = evaluate_seeds(problem, sets)
    np.testing.assert_allclose(res.F[:, 0], [9.0, 4.0, 3.5])  # largest first
    assert res.feasible.all() and problem.rows_seen == 4
