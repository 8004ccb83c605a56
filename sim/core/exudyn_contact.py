"""Exudyn contact geometry shared by the kinds: a planar polygon as the side walls of a prism."""

from __future__ import annotations

from typing import Any

import numpy as np


def add_polygon_walls(
    gc: Any, marker: int, vertices: np.ndarray, half_height: float, stiffness: float, damping: float
) -> None:
    """Give `GeneralContact` `gc` the side walls of `vertices` (counter-clockwise, body frame)
    extruded to z in [-half_height, half_height], two triangles per edge with outward normals
    and no caps (spheres in the plane z = 0 touch the walls only). `stiffness` and `damping`
    are this side's values: Exudyn combines the two sides' stiffnesses in series and their
    dampings in parallel, so pass 2 k and d / 2 for an effective k and d."""
    pts3, trigs = [], []
    h = half_height
    for i, a in enumerate(vertices):
        b = vertices[(i + 1) % len(vertices)]
        pts3 += [[a[0], a[1], -h], [b[0], b[1], -h], [b[0], b[1], h], [a[0], a[1], h]]
        trigs += [[4 * i, 4 * i + 1, 4 * i + 2], [4 * i, 4 * i + 2, 4 * i + 3]]
    gc.AddTrianglesRigidBodyBased(
        rigidBodyMarkerIndex=marker,
        contactStiffness=stiffness,
        contactDamping=damping,
        frictionMaterialIndex=0,
        pointList=pts3,
        triangleList=trigs,
    )
