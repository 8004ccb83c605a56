"""What an optimiser hands on: the final non-dominated (or best-first) set.

In its own light module so that the exact enumeration and its callers need not import the GA
(pymoo's NSGA-II pulls in scipy.spatial).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GAResult:
    """The final non-dominated (or best-first) set, feasible ones first."""

    X: np.ndarray
    F: np.ndarray
    G: np.ndarray
    feasible: np.ndarray
    n_evals: int
    generations: int
