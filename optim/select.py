"""Picking a few representative solutions from a front (for refinement and verification)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pymoo.indicators.hv import HV

from sim.core.problem import Objective


def as_min(F: np.ndarray, objectives: Sequence[Objective]) -> np.ndarray:
    """Objectives turned into minimisation form (maximised ones negated)."""
    sign = np.array([-1.0 if o.sense == "max" else 1.0 for o in objectives])
    return np.asarray(F, dtype=float) * sign


def unique_rows(F: np.ndarray, decimals: int = 12) -> np.ndarray:
    """Indices of the first occurrence of each distinct objective vector, in input order."""
    _, first = np.unique(np.round(F, decimals), axis=0, return_index=True)
    return np.sort(first)


def spread(F: np.ndarray, objectives: Sequence[Objective], count: int) -> list[int]:
    """Up to `count` indices spread evenly along the front, ordered by the first objective
    (best first), always including both ends. Deterministic."""
    if count <= 0 or len(F) == 0:
        return []
    idx = unique_rows(F)
    order = idx[np.argsort(as_min(F[idx], objectives)[:, 0], kind="stable")]
    if len(order) <= count:
        return [int(i) for i in order]
    picks = np.unique(np.round(np.linspace(0, len(order) - 1, count)).astype(int))
    return [int(order[p]) for p in picks]


def hypervolume(F: np.ndarray, objectives: Sequence[Objective], ref: np.ndarray) -> float:
    """Hypervolume of feasible points F against a reference point in minimisation form."""
    if len(F) == 0:
        return 0.0
    return float(HV(ref_point=np.asarray(ref, dtype=float))(as_min(F, objectives)))
