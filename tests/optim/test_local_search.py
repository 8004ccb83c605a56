"""The GA's Pareto local search (optim.local): which moves it makes, that each is tried once,
and that it fills a front in within the same budget."""

from __future__ import annotations

import numpy as np
import pytest

import optim.ga as ga_module
from optim.ga import run_ga
from optim.local import ArchiveNeighbours, box_moves, one_place_moves
from tests.optim.test_front_quality import rectangle_problem


def ones(n: int, *at: int) -> np.ndarray:
    x = np.zeros(n, bool)
    x[list(at)] = True
    return x


def as_sets(X: np.ndarray) -> list[tuple[int, ...]]:
    return [tuple(np.flatnonzero(x)) for x in X]


def test_moves_shift_one_one_a_place_either_way_around_the_boundary() -> None:
    moves = one_place_moves(ones(8, 0, 3, 4)[None])
    # 0 goes to 7 (around) or 1; 3 only to 2 (4 is taken); 4 only to 5
    assert as_sets(moves) == [(3, 4, 7), (1, 3, 4), (0, 2, 4), (0, 3, 5)]
    assert (moves.sum(axis=1) == 3).all()


def test_a_row_with_no_free_neighbour_has_no_moves() -> None:
    assert one_place_moves(np.ones((1, 4), bool)).shape == (0, 4)
    assert one_place_moves(np.zeros((0, 6), bool)).shape == (0, 6)


def test_neighbours_are_handed_out_once_and_never_an_evaluated_row() -> None:
    n = 10
    member = ones(n, 2, 6)
    moves = one_place_moves(member[None])  # (1,6) (3,6) (2,5) (2,7)
    search = ArchiveNeighbours()
    search.saw(moves[1:2])  # (3, 6) was evaluated already
    got = search.take(10, member[None])
    assert as_sets(got) == [(1, 6), (2, 5), (2, 7)]
    # explored: offering the same member again gives nothing
    assert len(search.take(10, member[None])) == 0
    # a new member: its moves, less those handed out before ((2, 7) was one of member's)
    # and those in `avoid` (this generation's offspring)
    other = ones(n, 2, 8)
    avoid = ones(n, 3, 8)[None]
    assert as_sets(search.take(10, np.stack([member, other]), avoid)) == [(1, 8), (2, 9)]


def test_take_stops_at_the_count_and_goes_on_where_it_stopped() -> None:
    member = ones(12, 3, 8)
    search = ArchiveNeighbours()
    first, rest = search.take(1, member[None]), search.take(10, member[None])
    assert as_sets(first) + as_sets(rest) == as_sets(one_place_moves(member[None]))


def test_box_moves_shift_every_finger_by_at_most_one_place_together() -> None:
    row = ones(10, 0, 4, 5)
    moves = as_sets(box_moves(row))
    # the 3^3 - 1 shifts, less those that put two fingers on one place or give the row back
    # (4 up and 5 down), each set once
    assert len(moves) == len(set(moves))
    assert (9, 3, 6) not in moves and (3, 6, 9) in moves  # all three moved, around the end
    assert (0, 4, 5) not in moves and (1, 4, 5) in moves
    assert (0, 5, 5) not in moves and (0, 4, 4) not in moves
    every = {
        tuple(sorted(((0 + a) % 10, 4 + b, 5 + c)))
        for a in (-1, 0, 1)
        for b in (-1, 0, 1)
        for c in (-1, 0, 1)
        if len({(0 + a) % 10, 4 + b, 5 + c}) == 3
    } - {(0, 4, 5)}
    assert set(moves) == every
    assert box_moves(np.ones(12, bool), max_moves=100).shape == (0, 12)


def test_the_best_member_by_each_objective_gets_its_box_moves_first() -> None:
    rows = np.stack([ones(12, 0, 6), ones(12, 3, 9)])
    F_min = np.array([[0.0, 5.0], [1.0, 4.0]])  # row 0 best by the first, row 1 by the second
    search = ArchiveNeighbours()
    got = as_sets(search.take(100, rows, None, F_min))
    box = as_sets(box_moves(rows[0])) + as_sets(box_moves(rows[1]))
    assert got[: len(box)] == box  # the extremes' boxes, then the one-place moves (in them)
    assert set(got) == set(box) | set(as_sets(one_place_moves(rows)))
    # an extreme is boxed once
    assert len(search.take(100, rows, None, F_min)) == 0


def test_local_search_keeps_the_budget_and_the_seed() -> None:
    problem = rectangle_problem()
    a = run_ga(problem, population=40, generations=30, seed=5)
    b = run_ga(problem, population=40, generations=30, seed=5)
    # the wide first generation (INITIAL_WIDTH x 40, less repeats), then 40 a generation
    assert 40 * 30 < a.n_evals <= ga_module.INITIAL_WIDTH * 40 + 40 * 29
    assert np.array_equal(a.X, b.X)


def moves_tried(monkeypatch: pytest.MonkeyPatch, share: float) -> float:
    """The share of the final archive's one-place moves the GA evaluated."""
    problem = rectangle_problem()
    evaluated: set[bytes] = set()
    inner = problem.evaluate

    def recording(X: np.ndarray):
        evaluated.update(np.asarray(x, bool).tobytes() for x in X)
        return inner(X)

    monkeypatch.setattr(problem, "evaluate", recording)
    monkeypatch.setattr(ga_module, "LOCAL_SHARE", share)
    r = run_ga(problem, population=40, generations=150, seed=2)
    moves = one_place_moves(r.X[r.feasible])
    return np.mean([m.tobytes() in evaluated for m in moves])


@pytest.mark.slow
def test_the_archives_neighbours_are_all_tried(monkeypatch: pytest.MonkeyPatch) -> None:
    with_search = moves_tried(monkeypatch, 0.1)
    without = moves_tried(monkeypatch, 0.0)
    # members that joined in the last generations may not be explored yet (0.95 and 0.73
    # when written)
    assert with_search >= 0.9 and without <= 0.8, (with_search, without)
