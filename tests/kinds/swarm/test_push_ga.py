"""The active-set GA of `sim/push_ga.py` on four robots around a box, worked by hand.

Robots push along the inward normals F of their places: bottom (0, 1), right (-1, 0), top
(0, -1), left (1, 0), with moments / size M. The objective is D . sum F over the active ones
(less a hair per robot), subject to |sum M - target| <= tol, at least one robot, and (when
given) |sum F| <= max_force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pymoo.core.problem import Problem

from sim.kinds.swarm.push_ga import ActiveSet, _ActiveSetProblem, choose_active, evaluate_sets

F = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])
M = np.array([0.5, -0.3, 0.5, -0.3])
ALL = np.array(list(itertools.product([0, 1], repeat=4)), bool)


def pymoo_eval(problem: Problem, X) -> tuple[np.ndarray, np.ndarray]:
    out = problem.evaluate(np.asarray(X, bool), return_as_dictionary=True)
    return out["F"], out["G"]


def test_the_objective_and_constraints_of_hand_picked_sets() -> None:
    D = np.array([1.0, 0.0])  # goal to the right: the left robot pushes, the right one pulls
    p = _ActiveSetProblem(D, F, M, moment_tol=0.2, moment_target=0.0, max_force=None)
    X = [[0, 0, 0, 1], [0, 1, 0, 0], [1, 0, 0, 1], [0, 0, 0, 0], [1, 1, 1, 1]]
    Fo, G = pymoo_eval(p, X)
    # minimised: -(gain - 0.001 per robot)
    np.testing.assert_allclose(Fo[:, 0], [-(1 - 0.001), -(-1 - 0.001), -(1 - 0.002), 0.0, 0.004])
    # |sum M - 0| - 0.2
    np.testing.assert_allclose(G[:, 0], [0.3 - 0.2, 0.3 - 0.2, 0.2 - 0.2, -0.2, 0.4 - 0.2])
    # at least one robot: 0.5 - count
    np.testing.assert_allclose(G[:, 1], [-0.5, -0.5, -1.5, 0.5, -3.5])
    # no force limit: always satisfied
    np.testing.assert_allclose(G[:, 2], -1.0)


def test_a_moment_target_and_a_force_limit() -> None:
    D = np.zeros(2)  # at the goal: only the heading is left
    p = _ActiveSetProblem(D, F, M, moment_tol=0.1, moment_target=1.0, max_force=0.5)
    _, G = pymoo_eval(p, [[1, 0, 1, 0], [1, 0, 0, 0], [1, 1, 0, 0]])
    np.testing.assert_allclose(G[:, 0], [0.0 - 0.1, 0.5 - 0.1, 0.8 - 0.1])  # |sum M - 1| - tol
    # |sum F| - 0.5: bottom and top cancel (0), bottom alone 1, bottom and right sqrt 2
    np.testing.assert_allclose(G[:, 2], [-0.5, 0.5, np.sqrt(2) - 0.5])


def test_evaluate_sets_reports_the_gain_and_the_net_moment() -> None:
    D = np.array([0.6, 0.8])
    gain, moment = evaluate_sets(np.array([[1, 1, 0, 0], [0, 0, 1, 1]]), D, F, M)
    np.testing.assert_allclose(gain, [0.8 - 0.6, -0.8 + 0.6])
    np.testing.assert_allclose(moment, [0.2, 0.2])


@pytest.mark.parametrize("angle", np.linspace(-np.pi, np.pi, 9))
def test_the_ga_finds_the_best_feasible_set(angle: float) -> None:
    """16 sets only: the GA (16 per generation, 8 generations) must find the best gain among
    those within the moment band, preferring fewer robots among equal gains."""
    D = np.array([np.cos(angle), np.sin(angle)])
    gain, mom = evaluate_sets(ALL, D, F, M)
    ok = (mom <= 0.3) & ALL.any(axis=1)
    score = np.where(ok, gain - 1e-3 * ALL.sum(axis=1), -np.inf)
    best = ALL[int(np.argmax(score))]
    got = choose_active(D, F, M, 0.3, population=16, generations=8, seed=4)
    assert isinstance(got, ActiveSet) and got.feasible
    assert got.active.dtype == bool and got.active.shape == (4,)
    assert got.gain == pytest.approx(gain[int(np.argmax(score))])
    assert got.active.sum() == best.sum()  # no robot more than needed
    g, m = evaluate_sets(got.active[None], D, F, M)
    assert got.gain == pytest.approx(g[0]) and got.moment == pytest.approx(m[0])
    assert got.moment <= 0.3


def test_nothing_feasible_reports_the_least_violating_set() -> None:
    """A moment target of 5 (no set gets near: the largest |sum M| is 1) with a band of 0.1:
    nothing is feasible; the reported set is the one closest to the target, both pushers with
    moment 0.5 (sum 1.0)."""
    D = np.array([1.0, 0.0])
    got = choose_active(D, F, M, 0.1, population=16, generations=6, seed=1, moment_target=5.0)
    assert got.feasible is False
    assert got.active.tolist() == [True, False, True, False]
    assert got.moment == pytest.approx(1.0) and got.gain == pytest.approx(0.0)


def test_the_force_limit_turns_the_object_in_place() -> None:
    """At the goal (D = 0) with a target moment 1.0 and |sum F| <= 0.01: bottom and top
    together (moments 0.5 + 0.5, forces cancelling) is the only set that meets it."""
    got = choose_active(
        np.zeros(2),
        F,
        M,
        0.05,
        population=16,
        generations=8,
        seed=2,
        moment_target=1.0,
        max_force=0.01,
    )
    assert got.feasible and got.active.tolist() == [True, False, True, False]


def test_same_seed_same_choice() -> None:
    D = np.array([1.0, 0.2])
    runs = [choose_active(D, F, M, 0.3, population=8, generations=2, seed=9) for _ in range(2)]
    assert np.array_equal(runs[0].active, runs[1].active)
    assert (runs[0].gain, runs[0].moment) == (runs[1].gain, runs[1].moment)


def test_a_force_limit_can_leave_nothing_feasible() -> None:
    """Target moment 0.5 (tol 0.05): only the bottom or the top robot alone meets it, each
    pushing with a unit force; a force limit of 0.01 rules both out."""
    D = np.array([0.0, 1.0])
    free = choose_active(D, F, M, 0.05, population=16, generations=6, seed=3, moment_target=0.5)
    assert free.feasible is True and free.active.tolist() == [True, False, False, False]
    capped = choose_active(
        D, F, M, 0.05, population=16, generations=6, seed=3, moment_target=0.5, max_force=0.01
    )
    assert capped.feasible is False


def test_the_budget_is_population_times_generations(monkeypatch) -> None:
    """Every generation evaluates `population` individuals (duplicates are kept: with four
    bits there are only 16 strings), and the run stops after `generations`."""
    rows: list[int] = []
    original = _ActiveSetProblem._evaluate

    def counting(self, X, out, *args, **kwargs):
        rows.append(len(X))
        return original(self, X, out, *args, **kwargs)

    monkeypatch.setattr(_ActiveSetProblem, "_evaluate", counting)
    choose_active(np.array([1.0, 0.0]), F, M, 0.3, population=12, generations=5, seed=1)
    assert rows == [12] * 5


def test_choose_active_prints_nothing(capsys) -> None:
    choose_active(np.array([1.0, 0.0]), F, M, 0.3, population=8, generations=2, seed=1)
    assert capsys.readouterr() == ("", "")
