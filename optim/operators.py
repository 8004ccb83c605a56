"""pymoo operators for bit strings with exactly k ones (k fingers on n candidate points), or
with a number of ones in a range (a swarm whose size the GA chooses).

pymoo's bit-flip operators drift the number of ones; these keep it exact, and draw only from
the `random_state` Generator pymoo passes in, so one seed gives one result.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.crossover import Crossover
from pymoo.core.mutation import Mutation
from pymoo.core.sampling import Sampling


def random_k_ones(n_rows: int, n: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """n_rows bit strings of length n, each with k ones at uniformly random places."""
    keys = rng.random((n_rows, n))
    idx = np.argpartition(keys, k - 1, axis=1)[:, :k]
    X = np.zeros((n_rows, n), dtype=bool)
    np.put_along_axis(X, idx, True, axis=1)
    return X


class KOnesSampling(Sampling):
    """Uniform random placements of k ones."""

    def __init__(self, k: int):
        super().__init__()
        self.k = k

    def _do(self, problem, n_samples, random_state=None, **kwargs):
        return random_k_ones(n_samples, problem.n_var, self.k, random_state)


class KOnesCrossover(Crossover):
    """Two parents give two children; each child keeps the ones both parents share and fills
    the rest at random from the ones only one parent has, so children have exactly k ones."""

    def __init__(self, k: int, prob: float = 0.9):
        super().__init__(2, 2, prob=prob)
        self.k = k

    def _do(self, problem, X, random_state=None, **kwargs):
        a, b = X[0].astype(bool), X[1].astype(bool)
        n_matings, n = a.shape
        both = a & b
        either = a ^ b
        need = self.k - both.sum(axis=1)  # ones still to place per mating
        children = np.empty((2, n_matings, n), dtype=bool)
        for c in range(2):
            # random keys on the candidates, pick the `need` smallest per row
            keys = np.where(either, random_state.random((n_matings, n)), np.inf)
            rank = np.argsort(np.argsort(keys, axis=1), axis=1)
            children[c] = both | (rank < need[:, None])
        return children


class KOnesMutation(Mutation):
    """Moves one finger: with probability `local` to a free neighbour within `reach` places
    (a small step along the boundary), otherwise to any free place; then, with probability
    `again`, moves another one, and so on (at most k moves)."""

    def __init__(self, prob: float = 0.9, local: float = 0.5, reach: int = 3, again: float = 0.0):
        super().__init__(prob=prob)
        self.local = local
        self.reach = reach
        self.again = again

    def _do(self, problem, X, random_state=None, **kwargs):
        X = X.astype(bool).copy()
        n_ind, n = X.shape
        rng = random_state
        rows = np.arange(n_ind)
        active = X.any(axis=1) & (~X).any(axis=1)
        k_max = int(X.sum(axis=1).max(initial=0))
        for _ in range(max(k_max, 1)):
            src = np.argmax(np.where(X, rng.random((n_ind, n)), -1.0), axis=1)
            anywhere = np.argmax(np.where(~X, rng.random((n_ind, n)), -1.0), axis=1)
            step = rng.integers(1, self.reach + 1, n_ind) * rng.choice([-1, 1], n_ind)
            near = (src + step) % n
            local = (rng.random(n_ind) < self.local) & ~X[rows, near]
            dst = np.where(local, near, anywhere)
            X[rows[active], src[active]] = False
            X[rows[active], dst[active]] = True
            if self.again <= 0:
                break
            active &= rng.random(n_ind) < self.again
            if not active.any():
                break
        return X


class RangeOnesSampling(Sampling):
    """Bit strings whose count of ones is uniform in [lo, hi], placed uniformly (swarm size N
    chosen by the GA itself, lecture 20)."""

    def __init__(self, lo: int, hi: int):
        super().__init__()
        self.lo, self.hi = lo, hi

    def _do(self, problem, n_samples, random_state=None, **kwargs):
        rng = random_state
        n = problem.n_var
        counts = rng.integers(self.lo, min(self.hi, n) + 1, n_samples)
        rank = np.argsort(np.argsort(rng.random((n_samples, n)), axis=1), axis=1)
        return rank < counts[:, None]


class RangeOnesCrossover(Crossover):
    """Two parents give two children with a count of ones drawn between the parents' counts:
    shared ones are kept first, then ones only one parent has, then (if still short) free
    places, so the count never leaves [lo, hi]."""

    def __init__(self, lo: int, hi: int, prob: float = 0.9):
        super().__init__(2, 2, prob=prob)
        self.lo, self.hi = lo, hi

    def _do(self, problem, X, random_state=None, **kwargs):
        rng = random_state
        a, b = X[0].astype(bool), X[1].astype(bool)
        n_matings, n = a.shape
        ca, cb = a.sum(axis=1), b.sum(axis=1)
        lo_c, hi_c = np.minimum(ca, cb), np.maximum(ca, cb)
        children = np.empty((2, n_matings, n), dtype=bool)
        for c in range(2):
            count = np.clip(rng.integers(lo_c, hi_c + 1), self.lo, self.hi)
            # priority: shared (0..1), one parent (1..2), neither (2..3), random within a class
            key = rng.random((n_matings, n)) + np.where(a & b, 0.0, np.where(a ^ b, 1.0, 2.0))
            rank = np.argsort(np.argsort(key, axis=1), axis=1)
            children[c] = rank < count[:, None]
        return children


class RangeOnesMutation(Mutation):
    """Moves one of the ones (as KOnesMutation), then with probability `resize` adds or drops
    one, staying within [lo, hi]."""

    def __init__(self, lo: int, hi: int, prob: float = 0.9, resize: float = 0.3, reach: int = 3):
        super().__init__(prob=prob)
        self.lo, self.hi = lo, hi
        self.resize = resize
        self.move = KOnesMutation(prob=1.0, reach=reach)

    def _do(self, problem, X, random_state=None, **kwargs):
        rng = random_state
        X = self.move._do(problem, X, random_state=rng)
        n_ind, n = X.shape
        rows = np.arange(n_ind)
        count = X.sum(axis=1)
        change = rng.random(n_ind) < self.resize
        grow = rng.random(n_ind) < 0.5
        grow = np.where(count <= self.lo, True, np.where(count >= self.hi, False, grow))
        add = np.argmax(np.where(~X, rng.random((n_ind, n)), -1.0), axis=1)
        drop = np.argmax(np.where(X, rng.random((n_ind, n)), -1.0), axis=1)
        do_add = change & grow & (count < min(self.hi, n))
        do_drop = change & ~grow & (count > self.lo)
        X[rows[do_add], add[do_add]] = True
        X[rows[do_drop], drop[do_drop]] = False
        return X
