"""`optim/select.py` on fronts worked by hand: minimisation form, distinct rows, evenly spread
picks with both ends, and the hypervolume of a staircase equal to its area."""

from __future__ import annotations

import numpy as np
import pytest

from optim.select import as_min, hypervolume, spread, unique_rows
from sim.core.problem import Objective

MAX_MIN = (Objective("quality", "max"), Objective("cost", "min"))
MIN_MIN = (Objective("a", "min"), Objective("b", "min"))


def test_as_min_negates_exactly_the_maximised_objectives() -> None:
    F = np.array([[2.0, 3.0], [-1.0, 0.5]])
    np.testing.assert_array_equal(as_min(F, MAX_MIN), [[-2.0, 3.0], [1.0, 0.5]])
    np.testing.assert_array_equal(as_min(F, MIN_MIN), F)
    both_max = (Objective("a", "max"), Objective("b", "max"))
    np.testing.assert_array_equal(as_min(F, both_max), -F)
    assert as_min([[1, 2]], MIN_MIN).dtype == float  # lists and ints are accepted


def test_unique_rows_keeps_first_occurrences_in_input_order() -> None:
    F = np.array([[3.0, 1.0], [1.0, 2.0], [3.0, 1.0], [0.5, 9.0], [1.0, 2.0]])
    assert unique_rows(F).tolist() == [0, 1, 3]


def test_unique_rows_merges_rows_equal_to_twelve_decimals_only() -> None:
    F = np.array([[1.0, 1.0], [1.0 + 3e-13, 1.0], [1.0 + 1e-9, 1.0]])
    assert unique_rows(F).tolist() == [0, 2]
    assert unique_rows(F, decimals=6).tolist() == [0]


# a front of five (quality max, cost min), given out of order, one point repeated
FRONT = np.array(
    [
        [3.0, 3.0],  # 0
        [1.0, 1.0],  # 1  worst quality, cheapest
        [5.0, 5.0],  # 2  best quality, dearest
        [2.0, 2.0],  # 3
        [4.0, 4.0],  # 4
        [3.0, 3.0],  # 5  = 0
    ]
)


def test_spread_orders_best_first_and_keeps_both_ends() -> None:
    assert spread(FRONT, MAX_MIN, 2) == [2, 1]  # best quality, then the other end
    assert spread(FRONT, MAX_MIN, 3) == [2, 0, 1]  # and the middle
    assert spread(FRONT, MAX_MIN, 5) == [2, 4, 0, 3, 1]  # every distinct point
    assert spread(FRONT, MAX_MIN, 50) == [2, 4, 0, 3, 1]  # never a repeat


def test_spread_with_a_minimised_first_objective_starts_at_the_smallest() -> None:
    assert spread(FRONT, MIN_MIN, 2) == [1, 2]
    assert spread(FRONT, MIN_MIN, 3) == [1, 0, 2]


def test_spread_picks_evenly_along_a_long_front() -> None:
    F = np.column_stack([np.arange(11.0), -np.arange(11.0)])  # index i has quality i
    picks = spread(F, MAX_MIN, 4)
    # positions 0, 3.33, 6.67, 10 along the best-first order 10, 9, ..., 0
    assert picks == [10, 7, 3, 0]
    assert spread(F, MAX_MIN, 1) == [10]


def test_spread_of_nothing() -> None:
    assert spread(FRONT, MAX_MIN, 0) == []
    assert spread(FRONT, MAX_MIN, -1) == []
    assert spread(np.zeros((0, 2)), MAX_MIN, 3) == []


def test_spread_breaks_ties_in_the_first_objective_by_input_order() -> None:
    F = np.array([[1.0, 3.0], [2.0, 1.0], [1.0, 2.0]])
    assert spread(F, MAX_MIN, 3) == [1, 0, 2]


def test_spread_keeps_input_order_among_many_ties() -> None:
    """A stable sort: 60 points equal in the first objective come out in input order."""
    F = np.column_stack([np.ones(60), np.random.default_rng(0).permutation(60) * 1.0])
    assert spread(F, MAX_MIN, 60) == list(range(60))


def test_spread_returns_plain_ints() -> None:
    assert all(type(i) is int for i in spread(FRONT, MAX_MIN, 3))
    assert all(type(i) is int for i in spread(FRONT, MAX_MIN, 50))


def test_hypervolume_of_a_staircase_is_its_area() -> None:
    """Points (1, 3), (2, 2), (3, 1) with reference (4, 4), both minimised: the dominated
    region is three columns of width 1 and heights 1, 2, 3, area 6."""
    F = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])
    assert hypervolume(F, MIN_MIN, np.array([4.0, 4.0])) == pytest.approx(6.0)
    # one point: a rectangle; a dominated extra point adds nothing
    assert hypervolume(F[:1], MIN_MIN, np.array([4.0, 4.0])) == pytest.approx(3.0)
    worse = np.vstack([F, [[3.5, 3.5]]])
    assert hypervolume(worse, MIN_MIN, np.array([4.0, 4.0])) == pytest.approx(6.0)


def test_hypervolume_of_a_maximised_objective_uses_its_negation() -> None:
    """Quality 3, 2, 1 (max) at cost 3, 2, 1 (min); in minimisation form (-3, 3), (-2, 2),
    (-1, 1) against reference (0, 4): columns of width 1, heights 1, 2, 3, area 6."""
    F = np.array([[3.0, 3.0], [2.0, 2.0], [1.0, 1.0]])
    ref = np.array([0.0, 4.0])
    assert hypervolume(F, MAX_MIN, ref) == pytest.approx(6.0)
    assert hypervolume(F[:1], MAX_MIN, [0, 4]) == pytest.approx(3.0)  # 3 wide, 1 high
    # quality 3 at cost 1 dominates the others: a 3 x 3 square
    assert hypervolume(np.array([[3.0, 1.0], [2.0, 2.0]]), MAX_MIN, ref) == pytest.approx(9.0)


def test_hypervolume_of_nothing_is_zero() -> None:
    assert hypervolume(np.zeros((0, 2)), MIN_MIN, np.array([1.0, 1.0])) == 0.0
    assert isinstance(hypervolume(np.array([[0.0, 0.0]]), MIN_MIN, [1.0, 1.0]), float)


def test_spread_of_one_solution_is_that_solution() -> None:
    assert spread(FRONT[:1], MAX_MIN, 3) == [0]
