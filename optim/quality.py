"""How close a front comes to the exact one: hypervolume ratio against the exact front.

Both fronts are put in minimisation form (maximised objectives negated) and normalised by the
exact front's own ideal point (best value of each objective) and nadir point (worst value of
each objective among its members) to [0, 1]; the reference point is 1.1 in every normalised
objective, the usual "nadir plus a tenth of the range". Why these choices:

- A fixed, far reference (such as a Problem's `hv_reference`, e.g. an angle sum of 4 pi) makes
  the volume mostly the empty box behind the front, so missing a whole end of the front costs
  a fraction of a percent: the ratio would say little.
- Normalising by the exact front's range weighs every objective alike, whatever its unit.
- A reference just beyond the nadir (not at it) lets the two extreme points count: at the
  nadir itself, a front missing its ends would lose nothing for them.

Points of the compared front beyond the reference count for nothing; the ratio can exceed 1
only if the compared front dominates exact points (then the "exact" front was not exact).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pymoo.indicators.hv import HV

from optim.select import as_min
from sim.core.problem import Objective

REFERENCE = 1.1  # in normalised objectives, where the exact front spans [0, 1]


@dataclass(frozen=True)
class FrontQuality:
    hv_ga: float
    hv_exact: float
    ratio: float

    def as_dict(self) -> dict[str, float]:
        """result.json's `front_quality`."""
        return {"hv_ga": self.hv_ga, "hv_exact": self.hv_exact, "ratio": self.ratio}


def normaliser(
    F_exact: np.ndarray, objectives: Sequence[Objective]
) -> tuple[np.ndarray, np.ndarray]:
    """Ideal point and range (nadir - ideal, 1 where an objective is constant) of the exact
    front, minimisation form."""
    E = as_min(np.asarray(F_exact, dtype=float).reshape(-1, len(objectives)), objectives)
    if len(E) == 0:
        raise ValueError("the exact front is empty")
    ideal = E.min(axis=0)
    span = E.max(axis=0) - ideal
    return ideal, np.where(span > 0, span, 1.0)


def normalised_hv(
    F: np.ndarray, objectives: Sequence[Objective], ideal: np.ndarray, span: np.ndarray
) -> float:
    """Hypervolume of natural-sense objective vectors F in the normalised space."""
    F = np.asarray(F, dtype=float).reshape(-1, len(objectives))
    if len(F) == 0:
        return 0.0
    Z = (as_min(F, objectives) - ideal) / span
    return float(HV(ref_point=np.full(len(objectives), REFERENCE))(Z))


def front_quality(
    F_ga: np.ndarray, F_exact: np.ndarray, objectives: Sequence[Objective]
) -> FrontQuality:
    """`{hv_ga, hv_exact, ratio}` of a front (feasible members only) against the exact front,
    in natural senses; see the module docstring for the normalisation."""
    ideal, span = normaliser(F_exact, objectives)
    hv_exact = normalised_hv(F_exact, objectives, ideal, span)
    hv_ga = normalised_hv(F_ga, objectives, ideal, span)
    return FrontQuality(hv_ga=hv_ga, hv_exact=hv_exact, ratio=hv_ga / hv_exact)
