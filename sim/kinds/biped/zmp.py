"""Zero moment point and support polygons.

The ZMP is the point of a support plane about which the ground's reaction has no moment in the
plane: with the total reaction (f, n about o) expressed in the plane's frame, x = -n_y / f_z,
y = n_x / f_z. The support plane is the stance sole in single support; in double support the
plane through both soles (flat ground, slope) or the horizontal one midway between them
(stairs), and the polygon is the convex hull of both soles there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from sim.kinds.biped import spatial as sp
from sim.kinds.biped.spatial import Mat, Vec


@dataclass(frozen=True)
class Support:
    """A support plane (origin, rotation: z is its normal) and a convex polygon in its x-y
    coordinates as half-planes A z <= b with unit rows (so b - A z is a distance)."""

    origin: np.ndarray
    rotation: np.ndarray
    A: np.ndarray
    b: np.ndarray
    outline: np.ndarray  # polygon vertices (k, 2), counter-clockwise

    @classmethod
    def from_points(cls, origin: np.ndarray, rotation: np.ndarray, points: np.ndarray) -> Support:
        """The hull of world points projected onto the plane."""
        local = (np.asarray(points, float) - origin) @ rotation
        hull = ConvexHull(local[:, :2])
        outline = local[hull.vertices, :2]
        eq = hull.equations  # [a, b, c]: a x + b y + c <= 0 inside, unit normals
        return cls(
            origin=np.asarray(origin, float),
            rotation=np.asarray(rotation, float),
            A=eq[:, :2].copy(),
            b=-eq[:, 2].copy(),
            outline=outline,
        )

    def world_outline(self) -> np.ndarray:
        """The polygon's vertices in the world, (k, 3)."""
        k = len(self.outline)
        local = np.column_stack([self.outline, np.zeros(k)])
        return self.origin + local @ self.rotation.T


@dataclass
class ZmpResult:
    local: tuple[Any, Any]  # ZMP in the plane's coordinates
    world: Vec
    margin: Any  # distance inside the polygon (< 0 outside), m
    normal_force: Any  # N, along the plane normal
    tangential_force: Any  # N, in the plane
    moment: Vec  # reaction moment about the ZMP (along the normal)


def zmp(ops: sp.Ops, support: Support, p0: Vec, f0: Vec, n0: Vec) -> ZmpResult:
    """ZMP of the reaction (f0, n0 about p0) on a support plane, and its margin."""
    o = sp.const_vec(support.origin)
    rot: Mat = tuple(sp.const_vec(row) for row in support.rotation)  # type: ignore[assignment]
    n_o = sp.add(n0, sp.cross(sp.sub(p0, o), f0))
    fl = sp.tmatvec(rot, f0)
    nl = sp.tmatvec(rot, n_o)
    x = -nl[1] / fl[2]
    y = nl[0] / fl[2]
    margins = [
        float(support.b[e]) - (float(support.A[e, 0]) * x + float(support.A[e, 1]) * y)
        for e in range(len(support.b))
    ]
    margin = margins[0]
    for m in margins[1:]:
        margin = ops.fmin(margin, m)
    world = sp.add(o, sp.matvec(rot, (x, y, 0.0)))
    moment = sp.sub(n_o, sp.cross(sp.sub(world, o), f0))
    tangential = ops.sqrt(fl[0] * fl[0] + fl[1] * fl[1])
    return ZmpResult((x, y), world, margin, fl[2], tangential, moment)


def smooth_margins(support: Support, local: tuple[Any, Any]) -> list[Any]:
    """b - A z per edge (each smooth; all >= margin means inside)."""
    x, y = local
    return [
        float(support.b[e]) - (float(support.A[e, 0]) * x + float(support.A[e, 1]) * y)
        for e in range(len(support.b))
    ]
