"""Pareto local search inside the GA: a share of each generation's offspring are moves of
the elitist archive's members, each move tried once.

NSGA-II finds the regions of a k-of-n front but fills them in slowly: a front can have more
points than the population (crowding drops them), and its members' neighbours are reached
only by chance mutations. So every archive member's one-place moves are tried, in archive
order. The ends of the front need more: there the best grasp by one objective can sit one
place away from the GA's for every finger at once, and moving any one finger alone breaks a
constraint (measured: the moment-sum end of a concave octagon, missed at 4 of 10 seeds). So the
archive's best member by each objective also gets its box moves, every finger shifted by -1, 0
or +1 together. The offspring these replace keep the budget (population x generations).
"""

from __future__ import annotations

import itertools
from collections import deque

import numpy as np


def one_place_moves(rows: np.ndarray) -> np.ndarray:
    """Every bit string that moves one of a row's ones one place (either way, around the
    boundary) to a free place, row by row, in a fixed order."""
    rows = np.asarray(rows, dtype=bool)
    m, n = rows.shape
    out = []
    for r in range(m):
        on = np.flatnonzero(rows[r])
        for i in on:
            for dst in ((i - 1) % n, (i + 1) % n):
                if not rows[r, dst]:
                    y = rows[r].copy()
                    y[i], y[dst] = False, True
                    out.append(y)
    return np.asarray(out, dtype=bool).reshape(-1, n)


def box_moves(row: np.ndarray, max_moves: int = 1000) -> np.ndarray:
    """Every bit string whose ones are the row's, each moved by -1, 0 or +1 place (not all
    0), the ones still distinct: the moves that shift several fingers at once, where each
    finger alone would break a constraint. None (an empty array) when there would be more
    than `max_moves`."""
    row = np.asarray(row, dtype=bool)
    n = len(row)
    on = np.flatnonzero(row)
    if 3 ** len(on) - 1 > max_moves:
        return np.zeros((0, n), dtype=bool)
    offsets = np.array(list(itertools.product((-1, 0, 1), repeat=len(on))), dtype=int)
    offsets = offsets[np.any(offsets != 0, axis=1)]
    places = np.sort((on[None, :] + offsets) % n, axis=1)
    places = places[np.all(np.diff(places, axis=1) > 0, axis=1) & np.any(places != on, axis=1)]
    _, first = np.unique(places, axis=0, return_index=True)  # two shifts can give one set
    places = places[np.sort(first)]
    X = np.zeros((len(places), n), dtype=bool)
    np.put_along_axis(X, places, True, axis=1)
    return X


class ArchiveNeighbours:
    """Hands out, on request, unevaluated one-place moves of archive members not yet
    explored. Knows every row evaluated so far (`saw`), so no move is evaluated twice."""

    def __init__(self) -> None:
        self._evaluated: set[bytes] = set()
        self._explored: set[bytes] = set()
        self._queue: deque[np.ndarray] = deque()
        self._boxed: set[bytes] = set()
        self._urgent: deque[np.ndarray] = deque()

    def saw(self, X: np.ndarray) -> None:
        self._evaluated.update(row.tobytes() for row in np.asarray(X, dtype=bool))

    def take(
        self,
        count: int,
        archive_rows: np.ndarray,
        avoid: np.ndarray | None = None,
        archive_F: np.ndarray | None = None,
    ) -> np.ndarray:
        """Up to `count` fresh moves, none equal to a row of `avoid` (this generation's
        offspring): first the box moves of the archive's extremes (its best member by each
        objective of `archive_F`, minimised), then one-place moves of the members not
        explored yet."""
        skip = set() if avoid is None else {r.tobytes() for r in np.asarray(avoid, dtype=bool)}
        if archive_F is not None and len(archive_F):
            for i in sorted(set(np.argmin(archive_F, axis=0).tolist())):
                key = archive_rows[i].tobytes()
                if key not in self._boxed:
                    self._boxed.add(key)
                    self._urgent.extend(box_moves(archive_rows[i]))
        picked: list[np.ndarray] = []
        while len(picked) < count:
            if self._urgent:
                row = self._urgent.popleft()
            elif self._queue:
                row = self._queue.popleft()
            else:
                fresh = [r for r in archive_rows if r.tobytes() not in self._explored]
                if not fresh:
                    break
                self._explored.update(r.tobytes() for r in fresh)
                self._queue.extend(one_place_moves(np.asarray(fresh)))
                continue
            key = row.tobytes()
            if key not in self._evaluated and key not in skip:
                self._evaluated.add(key)
                picked.append(row)
        return np.asarray(picked, dtype=bool).reshape(-1, archive_rows.shape[-1])
