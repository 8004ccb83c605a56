"""The k-ones operators keep exactly k ones, whatever they are given (property tests)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from optim.operators import KOnesCrossover, KOnesMutation, KOnesSampling, random_k_ones


class _P:
    def __init__(self, n: int):
        self.n_var = n


dims = st.tuples(st.integers(2, 80), st.integers(1, 40), st.integers(0, 2**32 - 1)).filter(
    lambda t: t[1] < t[0]
)


@settings(max_examples=60, deadline=None)
@given(dims, st.integers(1, 30))
def test_sampling_crossover_mutation_keep_k(d, rows) -> None:
    n, k, seed = d
    rng = np.random.default_rng(seed)
    X = KOnesSampling(k)._do(_P(n), rows, random_state=rng)
    assert X.shape == (rows, n) and (X.sum(axis=1) == k).all()
    parents = np.stack([X, random_k_ones(rows, n, k, rng)])
    kids = KOnesCrossover(k)._do(_P(n), parents, random_state=rng)
    assert kids.shape == (2, rows, n) and (kids.sum(axis=2) == k).all()
    # children only use places a parent had
    assert not (kids & ~(parents[0] | parents[1])[None]).any()
    mutated = KOnesMutation()._do(_P(n), X, random_state=rng)
    assert (mutated.sum(axis=1) == k).all()
    assert ((mutated != X).sum(axis=1) <= 2).all()


def test_operators_are_deterministic_for_a_seed() -> None:
    a = KOnesMutation()._do(
        _P(30),
        random_k_ones(10, 30, 4, np.random.default_rng(1)),
        random_state=np.random.default_rng(5),
    )
    b = KOnesMutation()._do(
        _P(30),
        random_k_ones(10, 30, 4, np.random.default_rng(1)),
        random_state=np.random.default_rng(5),
    )
    assert (a == b).all()


def test_mutation_moves_several_fingers_sometimes_and_keeps_k() -> None:
    X = random_k_ones(400, 40, 4, np.random.default_rng(2))
    moved = KOnesMutation(again=0.3)._do(_P(40), X, random_state=np.random.default_rng(3))
    assert (moved.sum(axis=1) == 4).all()
    changed = (moved != X).sum(axis=1) // 2  # fingers that ended elsewhere
    assert changed.max() <= 4
    # about 3 in 10 move a second finger (a move can land back, so a little fewer)
    assert 0.15 < np.mean(changed >= 2) < 0.4
