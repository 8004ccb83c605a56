"""Front quality as a hypervolume ratio against the exact front, and the GA reaching it."""

from __future__ import annotations

import numpy as np
import pytest

from optim.exact import solve_exact
from optim.ga import run_ga
from optim.quality import front_quality
from sim.core.problem import Objective
from sim.core.scenario import parse_scenario
from sim.kinds.grasp.problem import GraspProblem

OBJ = (Objective("moment", "max"), Objective("angle", "min"))


def test_ratio_is_taken_in_the_exact_fronts_normalised_box() -> None:
    # exact front (natural senses): (1, 1) and (0, 0) -> normalised (0, 1) and (1, 0); with the
    # reference at 1.1: two 1.1 x 0.1 strips overlapping in a 0.1 x 0.1 square = 0.21
    exact = np.array([[1.0, 1.0], [0.0, 0.0]])
    q = front_quality(exact[1:], exact, OBJ)
    assert q.hv_exact == pytest.approx(0.21)
    assert q.hv_ga == pytest.approx(0.11)
    assert q.ratio == pytest.approx(0.11 / 0.21)
    assert front_quality(exact, exact, OBJ).ratio == pytest.approx(1.0)


def test_ratio_does_not_depend_on_units() -> None:
    rng = np.random.default_rng(3)
    exact = np.column_stack([np.linspace(0, 1, 20), np.linspace(0, 1, 20) ** 2])
    ga = exact[rng.permutation(20)[:12]] * [0.98, 1.02]
    scaled = front_quality(ga * [1e3, 1e-3], exact * [1e3, 1e-3], OBJ).ratio
    assert scaled == pytest.approx(front_quality(ga, exact, OBJ).ratio)
    # missing an end of the front costs far more than the fixed-reference box would say
    assert front_quality(exact[:-3], exact, OBJ).ratio < 0.97


def rectangle_problem() -> GraspProblem:
    # the lecture's constraints on a 40-candidate rectangle: the feasible set falls into
    # pieces that one-finger moves do not connect, the low-angle end in small ones
    text = (
        "name: t\nkind: grasp\nobject: {shape: rectangle, width: 0.2, height: 0.1}\n"
        "closure: form\nboundary_points: 40\nmin_closure_margin: 0\nfinger_radius: 0.0001\n"
        "min_spacing: 0.01485\n"
    )
    return GraspProblem(parse_scenario(text, "t.yaml"))


@pytest.mark.slow
def test_ga_front_reaches_the_exact_front() -> None:
    problem = rectangle_problem()
    exact = solve_exact(problem)
    for seed in (1, 2, 3):
        ga = run_ga(problem, population=100, generations=100, seed=seed)
        ratio = front_quality(ga.F[ga.feasible], exact.F, problem.objectives).ratio
        assert ratio >= 0.99, f"seed {seed}: {ratio:.4f}"


@pytest.mark.slow
def test_same_seed_same_front() -> None:
    problem = rectangle_problem()
    a = run_ga(problem, population=40, generations=30, seed=5)
    b = run_ga(problem, population=40, generations=30, seed=5)
    assert np.array_equal(a.X, b.X) and np.array_equal(a.F, b.F)
    c = run_ga(problem, population=40, generations=30, seed=6)
    assert not (a.X.shape == c.X.shape and np.array_equal(a.X, c.X))


@pytest.mark.slow
def test_archive_keeps_more_of_the_front_than_the_population_holds() -> None:
    problem = rectangle_problem()  # 27 distinct objective vectors on its exact front
    ga = run_ga(problem, population=20, generations=100, seed=1)
    assert len(np.unique(ga.F, axis=0)) > 20
    assert ga.feasible.all()
    np.testing.assert_array_equal(problem.evaluate(ga.X).F, ga.F)
    # and nothing in it is dominated by another member
    sign = np.array([-1.0, 1.0])
    M = ga.F * sign
    worse = (M[:, None] >= M[None]).all(-1) & (M[:, None] > M[None]).any(-1)
    assert not worse.any()
