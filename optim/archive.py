"""The non-dominated feasible set of everything evaluated so far (an elitist archive).

NSGA-II keeps at most `population` members, and a front can have more distinct points than
that (a random convex polygon with 64 candidates: 356); crowding then drops good points the
GA has already paid for. The archive keeps every non-dominated feasible row it is offered,
so the reported front is the best of all evaluations, not of the last population. The exact
enumeration uses the same merge.
"""

from __future__ import annotations

import numpy as np
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting


def non_dominated(F_min: np.ndarray) -> np.ndarray:
    """Indices of the non-dominated rows of F_min (minimisation), ties on every objective all
    kept, in input order."""
    if len(F_min) == 0:
        return np.zeros(0, dtype=int)
    if F_min.shape[1] == 1:
        return np.flatnonzero(F_min[:, 0] == F_min[:, 0].min())
    front = NonDominatedSorting().do(F_min, only_non_dominated_front=True)
    return np.sort(np.asarray(front, dtype=int))


class ParetoArchive:
    """Rows (decision vectors, or any per-solution array), their minimisation-form objectives
    and constraints, kept while non-dominated; in order of arrival, each row once."""

    def __init__(self, row_shape: tuple[int, ...], n_obj: int, n_con: int, dtype=bool):
        self.rows = np.zeros((0, *row_shape), dtype=dtype)
        self.F_min = np.zeros((0, n_obj))
        self.G = np.zeros((0, n_con))
        self._seen: set[bytes] = set()

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, rows: np.ndarray, F_min: np.ndarray, G: np.ndarray) -> None:
        """Offer candidates (all assumed feasible); keeps the merged non-dominated set."""
        if len(rows) == 0:
            return
        own = non_dominated(F_min)  # the batch's own front first: usually small
        fresh = []
        for i in own:
            key = rows[i].tobytes()
            if key not in self._seen:
                fresh.append(i)
        if not fresh:
            return
        keep = np.asarray(fresh)
        rows = np.concatenate([self.rows, rows[keep]])
        F_all = np.concatenate([self.F_min, F_min[keep]])
        G_all = np.concatenate([self.G, G[keep]])
        nd = non_dominated(F_all)
        if len(nd) == len(F_all) - len(keep) and np.array_equal(nd, np.arange(len(nd))):
            return  # nothing new survived
        self.rows, self.F_min, self.G = rows[nd], F_all[nd], G_all[nd]
        self._seen = {r.tobytes() for r in self.rows}
