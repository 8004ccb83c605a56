"""What the bit-string operators do, not only what they keep: mutation moves exactly one one
(locally by 1..reach places, else anywhere free), crossover keeps what both parents share,
the range operators resize by one within [lo, hi], and sampling is uniform."""

from __future__ import annotations

import numpy as np
import pytest

from optim.operators import (
    KOnesCrossover,
    KOnesMutation,
    KOnesSampling,
    RangeOnesCrossover,
    RangeOnesMutation,
    RangeOnesSampling,
    random_k_ones,
)


class _P:
    def __init__(self, n: int):
        self.n_var = n


def single_one(rows: int, n: int, at: int) -> np.ndarray:
    X = np.zeros((rows, n), bool)
    X[:, at] = True
    return X


def circular_offset(src: np.ndarray, dst: np.ndarray, n: int) -> np.ndarray:
    """dst - src wrapped into [-n/2, n/2)."""
    return (dst - src + n // 2) % n - n // 2


# ------------------------------------------------------------------------------- mutation


def test_mutation_moves_exactly_one_one_in_every_row_that_can_move() -> None:
    rng = np.random.default_rng(3)
    X = random_k_ones(500, 20, 4, rng)
    M = KOnesMutation()._do(_P(20), X, random_state=rng)
    gone, new = X & ~M, M & ~X
    assert (gone.sum(axis=1) == 1).all() and (new.sum(axis=1) == 1).all()
    assert (M.sum(axis=1) == 4).all()


@pytest.mark.parametrize("fill", [0, 1])
def test_rows_without_a_free_or_an_occupied_place_stay_as_they_are(fill: int) -> None:
    X = np.full((5, 8), bool(fill))
    M = KOnesMutation()._do(_P(8), X, random_state=np.random.default_rng(0))
    assert (M == X).all()


def test_a_local_move_steps_one_to_reach_places_either_way_never_zero() -> None:
    """With local = 1 a lone one always moves to a neighbour 1..reach away, every offset about
    equally often (1/6 each for reach 3)."""
    n, rows, reach = 60, 6000, 3
    X = single_one(rows, n, 30)
    M = KOnesMutation(local=1.0, reach=reach)._do(_P(n), X, random_state=np.random.default_rng(1))
    dst = np.argmax(M, axis=1)
    offset = circular_offset(np.full(rows, 30), dst, n)
    values, counts = np.unique(offset, return_counts=True)
    assert values.tolist() == [-3, -2, -1, 1, 2, 3]
    # binomial(6000, 1/6): sd ~29, so +-150 is five standard deviations
    assert np.all(np.abs(counts - rows / 6) < 150), counts


def test_local_moves_wrap_around_the_boundary() -> None:
    n = 10
    X = single_one(2000, n, 0)
    M = KOnesMutation(local=1.0, reach=2)._do(_P(n), X, random_state=np.random.default_rng(2))
    assert set(np.argmax(M, axis=1).tolist()) == {8, 9, 1, 2}


def test_reach_one_moves_to_a_direct_neighbour() -> None:
    X = single_one(500, 30, 7)
    M = KOnesMutation(local=1.0, reach=1)._do(_P(30), X, random_state=np.random.default_rng(4))
    assert set(np.argmax(M, axis=1).tolist()) == {6, 8}


def test_a_global_move_lands_anywhere_free_uniformly() -> None:
    """With local = 0 the one moves to any other place, each about equally often."""
    n, rows = 12, 11000
    X = single_one(rows, n, 5)
    M = KOnesMutation(local=0.0)._do(_P(n), X, random_state=np.random.default_rng(5))
    dst = np.argmax(M, axis=1)
    values, counts = np.unique(dst, return_counts=True)
    assert values.tolist() == [i for i in range(n) if i != 5]
    assert np.all(np.abs(counts - rows / 11) < 150), counts  # sd ~30


def test_half_the_moves_are_local_by_default() -> None:
    n, rows = 200, 4000
    X = single_one(rows, n, 100)
    M = KOnesMutation()._do(_P(n), X, random_state=np.random.default_rng(6))
    near = np.abs(circular_offset(np.full(rows, 100), np.argmax(M, axis=1), n)) <= 3
    # local half (always near) + the global half landing near by chance (6/199)
    expected = rows * (0.5 + 0.5 * 6 / 199)
    assert abs(near.sum() - expected) < 200, near.sum()  # sd ~32


def test_a_local_move_onto_an_occupied_place_goes_anywhere_free_instead() -> None:
    """Two neighbours: a local step of one onto the other is refused (the move goes to a free
    place), so the count stays and the two never merge."""
    n = 50
    X = np.zeros((3000, n), bool)
    X[:, [20, 21]] = True
    M = KOnesMutation(local=1.0, reach=1)._do(_P(n), X, random_state=np.random.default_rng(7))
    assert (M.sum(axis=1) == 2).all()
    moved_from_20 = ~M[:, 20]
    dst = np.argmax(M & ~X, axis=1)
    # from 20 the free neighbour is 19 (21 is taken); from 21 it is 22
    assert set(dst[moved_from_20 & (dst != 19)]) <= set(range(n)) - {19, 20, 21}
    local_ok = dst[moved_from_20] == 19
    assert 0.3 < local_ok.mean() < 0.7  # step -1 local, step +1 refused -> anywhere


def test_the_moving_one_is_chosen_uniformly() -> None:
    X = np.zeros((8000, 40), bool)
    X[:, [3, 13, 23, 33]] = True
    M = KOnesMutation()._do(_P(40), X, random_state=np.random.default_rng(8))
    moved = np.argmax(X & ~M, axis=1)
    values, counts = np.unique(moved, return_counts=True)
    assert values.tolist() == [3, 13, 23, 33]
    assert np.all(np.abs(counts - 2000) < 200), counts  # sd ~39


def test_mutation_defaults() -> None:
    m = KOnesMutation()
    assert (m.local, m.reach) == (0.5, 3)


# ------------------------------------------------------------------------------- crossover


def test_crossover_keeps_the_shared_ones_and_draws_the_rest_from_either_parent() -> None:
    rng = np.random.default_rng(9)
    a = random_k_ones(400, 30, 6, rng)
    b = random_k_ones(400, 30, 6, rng)
    kids = KOnesCrossover(6)._do(_P(30), np.stack([a, b]), random_state=rng)
    both, either = a & b, a | b
    for child in kids:
        assert (child.sum(axis=1) == 6).all()
        assert not (both & ~child).any()  # what both parents share is kept
        assert not (child & ~either).any()  # nothing neither parent has
    # the two children are drawn independently: they differ somewhere
    assert (kids[0] != kids[1]).any()


def test_crossover_of_identical_parents_gives_the_parent() -> None:
    a = random_k_ones(50, 20, 5, np.random.default_rng(10))
    kids = KOnesCrossover(5)._do(_P(20), np.stack([a, a]), random_state=np.random.default_rng(0))
    assert (kids == a[None]).all()


def test_crossover_picks_each_unshared_one_about_half_the_time() -> None:
    a = np.zeros((4000, 10), bool)
    b = np.zeros((4000, 10), bool)
    a[:, [0, 1]] = True
    b[:, [0, 2]] = True  # shared 0; 1 or 2 for the second one
    kids = KOnesCrossover(2)._do(_P(10), np.stack([a, b]), random_state=np.random.default_rng(11))
    share = kids[..., 1].mean()
    assert kids[..., 0].all() and abs(share - 0.5) < 0.03


def test_crossover_defaults() -> None:
    c = KOnesCrossover(3)
    assert c.k == 3 and (c.n_parents, c.n_offsprings) == (2, 2)


# ------------------------------------------------------------------------------- sampling


def test_k_ones_sampling_is_uniform_over_places() -> None:
    X = KOnesSampling(3)._do(_P(12), 12000, random_state=np.random.default_rng(12))
    assert (X.sum(axis=1) == 3).all()
    freq = X.mean(axis=0)
    assert np.all(np.abs(freq - 3 / 12) < 0.02), freq


def test_random_k_ones_shape_and_count() -> None:
    X = random_k_ones(7, 9, 9, np.random.default_rng(0))
    assert X.shape == (7, 9) and X.all()
    X = random_k_ones(7, 9, 1, np.random.default_rng(0))
    assert (X.sum(axis=1) == 1).all()


def test_range_sampling_draws_every_count_in_range_uniformly() -> None:
    X = RangeOnesSampling(3, 6)._do(_P(20), 8000, random_state=np.random.default_rng(13))
    counts = X.sum(axis=1)
    values, n = np.unique(counts, return_counts=True)
    assert values.tolist() == [3, 4, 5, 6]
    assert np.all(np.abs(n - 2000) < 200), n
    assert np.all(np.abs(X.mean(axis=0) - counts.mean() / 20) < 0.02)


def test_range_sampling_caps_the_count_at_the_string_length() -> None:
    X = RangeOnesSampling(2, 50)._do(_P(6), 600, random_state=np.random.default_rng(14))
    counts = X.sum(axis=1)
    assert counts.min() == 2 and counts.max() == 6


# ------------------------------------------------------------------------------- range ops


def test_range_crossover_count_lies_between_the_parents_and_prefers_their_ones() -> None:
    rng = np.random.default_rng(15)
    a = RangeOnesSampling(3, 9)._do(_P(30), 500, random_state=rng)
    b = RangeOnesSampling(3, 9)._do(_P(30), 500, random_state=rng)
    kids = RangeOnesCrossover(3, 9)._do(_P(30), np.stack([a, b]), random_state=rng)
    ca, cb = a.sum(axis=1), b.sum(axis=1)
    both, either = a & b, a | b
    for child in kids:
        c = child.sum(axis=1)
        assert (np.minimum(ca, cb) <= c).all() and (c <= np.maximum(ca, cb)).all()
        # the count never exceeds the larger parent's, which holds at most |a | b| ones,
        # so a child takes only places a parent had, and all the shared ones fit
        assert not (child & ~either).any()
        assert not (both & ~child).any()
    # both ends of the count range are reached where the parents differ
    differ = ca != cb
    got = kids[0].sum(axis=1)[differ]
    assert (got == np.minimum(ca, cb)[differ]).any() and (got == np.maximum(ca, cb)[differ]).any()


def test_range_crossover_fills_from_free_places_only_when_short() -> None:
    """Parents with 2 ones each and lo = 4: the child takes both parents' ones first, then
    free places."""
    a = np.zeros((300, 12), bool)
    b = np.zeros((300, 12), bool)
    a[:, [0, 1]] = True
    b[:, [1, 2]] = True
    kids = RangeOnesCrossover(4, 6)._do(
        _P(12), np.stack([a, b]), random_state=np.random.default_rng(16)
    )
    for child in kids:
        assert (child.sum(axis=1) == 4).all()
        assert child[:, [0, 1, 2]].all()


def test_range_crossover_clips_to_hi() -> None:
    a = np.zeros((100, 12), bool)
    a[:, :8] = True
    kids = RangeOnesCrossover(2, 5)._do(
        _P(12), np.stack([a, a]), random_state=np.random.default_rng(17)
    )
    assert (kids.sum(axis=2) == 5).all() and not kids[..., 8:].any()


def test_range_mutation_without_resizing_only_moves() -> None:
    rng = np.random.default_rng(18)
    X = RangeOnesSampling(3, 8)._do(_P(25), 400, random_state=rng)
    M = RangeOnesMutation(3, 8, resize=0.0)._do(_P(25), X, random_state=rng)
    assert (M.sum(axis=1) == X.sum(axis=1)).all()
    assert ((M != X).sum(axis=1) == 2).all()  # one one moved


def test_range_mutation_resizes_by_exactly_one_within_the_range() -> None:
    rng = np.random.default_rng(19)
    X = RangeOnesSampling(3, 8)._do(_P(25), 3000, random_state=rng)
    M = RangeOnesMutation(3, 8, resize=1.0)._do(_P(25), X, random_state=rng)
    before, after = X.sum(axis=1), M.sum(axis=1)
    assert (np.abs(after - before) == 1).all()
    assert after.min() >= 3 and after.max() <= 8
    assert (after[before == 3] == 4).all()  # at lo: only grows
    assert (after[before == 8] == 7).all()  # at hi: only shrinks
    mid = (before > 3) & (before < 8)
    grew = (after[mid] > before[mid]).mean()
    assert abs(grew - 0.5) < 0.05


def test_range_mutation_resizes_about_resize_of_the_time() -> None:
    rng = np.random.default_rng(20)
    X = RangeOnesSampling(4, 6)._do(_P(25), 4000, random_state=rng)
    M = RangeOnesMutation(3, 8)._do(_P(25), X, random_state=rng)
    changed = (M.sum(axis=1) != X.sum(axis=1)).mean()
    assert abs(changed - 0.3) < 0.03  # default resize 0.3


def test_range_mutation_of_a_full_string_cannot_grow() -> None:
    X = np.ones((50, 6), bool)
    M = RangeOnesMutation(2, 10, resize=1.0)._do(_P(6), X, random_state=np.random.default_rng(21))
    # no room to add: a row drawn to grow stays full, one drawn to shrink loses one
    assert set(M.sum(axis=1).tolist()) == {5, 6}


def test_range_mutation_moves_locally_with_its_reach() -> None:
    n, rows = 80, 3000
    X = single_one(rows, n, 40)
    X[:, 10] = True  # a second one far away
    op = RangeOnesMutation(1, 5, resize=0.0, reach=2)
    assert op.move.reach == 2 and op.move.prob.value == 1.0
    M = op._do(_P(n), X, random_state=np.random.default_rng(22))
    assert ((M != X).sum(axis=1) == 2).all()


def test_rows_that_cannot_move_stay_while_the_others_move() -> None:
    X = random_k_ones(6, 10, 3, np.random.default_rng(23))
    X[0] = False  # nothing to move
    X[1] = True  # nowhere to move to
    M = KOnesMutation()._do(_P(10), X, random_state=np.random.default_rng(24))
    assert not M[0].any() and M[1].all()
    assert ((M[2:] != X[2:]).sum(axis=1) == 2).all()


@pytest.mark.parametrize("start", [0, 5])
def test_range_mutation_adds_and_drops_uniformly_chosen_places(start: int) -> None:
    n, rows = 10, 10000
    X = np.zeros((rows, n), bool)
    X[:, start : start + 5] = True
    op = RangeOnesMutation(1, 9, resize=1.0)
    op.move = KOnesMutation(prob=1.0, local=0.0)
    M = op._do(_P(n), X, random_state=np.random.default_rng(25))
    grown = M.sum(axis=1) == 6
    assert 0.45 < grown.mean() < 0.55
    # the move, the add and the drop each pick uniformly: the five places that started
    # occupied end up alike, and so do the five that started free
    occupancy = M.mean(axis=0)
    assert np.ptp(occupancy[:5]) < 0.04 and np.ptp(occupancy[5:]) < 0.04, occupancy


def test_range_crossover_picks_among_one_parent_ones_at_random() -> None:
    a = np.zeros((4000, 10), bool)
    b = np.zeros((4000, 10), bool)
    a[:, [0, 1, 2]] = True
    b[:, [0, 3]] = True  # shared 0; the child's 2 or 3 ones take 1, 2 or 3 at random
    kids = RangeOnesCrossover(2, 3)._do(
        _P(10), np.stack([a, b]), random_state=np.random.default_rng(26)
    )
    assert kids[..., 0].all()
    two = kids.sum(axis=2) == 2
    picked = kids[two][:, [1, 2, 3]].mean(axis=0)
    assert np.all(np.abs(picked - 1 / 3) < 0.04), picked


def test_operator_defaults() -> None:
    """The documented defaults (docstrings and lecture): crossover and mutation probability
    0.9, local share 0.5, reach 3, resize 0.3, two parents to two children."""
    for op in (KOnesCrossover(3), RangeOnesCrossover(2, 5)):
        assert op.prob.value == 0.9 and (op.n_parents, op.n_offsprings) == (2, 2)
    assert KOnesMutation().prob.value == 0.9
    rm = RangeOnesMutation(2, 5)
    assert rm.prob.value == 0.9 and rm.resize == 0.3 and rm.move.reach == 3
    assert (rm.lo, rm.hi) == (2, 5)
    rs = RangeOnesSampling(2, 5)
    assert (rs.lo, rs.hi) == (2, 5)


def test_a_single_finger_moves_once_even_when_moves_may_repeat() -> None:
    """`again` repeats moves up to k per row (here k = 1): one step of one place, never two,
    however many fingers the population holds in all."""
    X = single_one(500, 30, 7)
    op = KOnesMutation(local=1.0, reach=1, again=1.0)
    M = op._do(_P(30), X, random_state=np.random.default_rng(5))
    assert (M.sum(axis=1) == 1).all()
    assert set(np.argmax(M, axis=1).tolist()) == {6, 8}
