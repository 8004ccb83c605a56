"""Pure mappings from frame data to the arrays Rerun's archetypes take (no Rerun calls).

Foxglove geometry is 3D. Every point is posed in 3D; with `dims=2` (a planar scene drawn in
a 2D view) the z is dropped, with `dims=3` it is kept.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from sim.core.transforms import quat_rotate

Json = Mapping[str, Any]
MAX_LIST = 16  # longer lists are not plotted as scalars (a trajectory is not a time series)
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ORIGIN = {"x": 0.0, "y": 0.0, "z": 0.0}


def quat(q: Json) -> tuple[float, float, float, float]:
    """A Foxglove quaternion dict as (x, y, z, w)."""
    return (float(q["x"]), float(q["y"]), float(q["z"]), float(q["w"]))


def rotate(q: Json, v: Sequence[float]) -> tuple[float, float, float]:
    """Vector `v` rotated by unit quaternion `q` ({x, y, z, w})."""
    return quat_rotate(quat(q), v)


def _pose_parts(pose: Json | None) -> tuple[Json, Json]:
    if not pose:
        return _ORIGIN, _IDENTITY
    return pose.get("position") or _ORIGIN, pose.get("orientation") or _IDENTITY


def apply_pose(pose: Json | None, point: Json, dims: int = 2) -> tuple[float, ...]:
    """`point` given in the frame of `pose`, in the parent frame ((x, y) or (x, y, z))."""
    position, orientation = _pose_parts(pose)
    x, y, z = rotate(orientation, (point["x"], point["y"], point.get("z", 0.0)))
    out = (position["x"] + x, position["y"] + y, position.get("z", 0.0) + z)
    return out[:dims]


def rgba(color: Json | None) -> tuple[int, int, int, int]:
    """Foxglove colour (floats in [0, 1]) as 8-bit RGBA."""
    if not color:
        return (255, 255, 255, 255)
    return tuple(  # type: ignore[return-value]
        round(255 * min(1.0, max(0.0, float(color[k])))) for k in ("r", "g", "b", "a")
    )


def _radius(size: float, scale_invariant: bool) -> float:
    """Rerun radii: positive in scene units, negative in UI points (Foxglove's pixels)."""
    return -0.5 * size if scale_invariant else 0.5 * size


def line_strips(
    lines: Sequence[Json], dims: int = 2
) -> tuple[list[np.ndarray], list[tuple], list[float]]:
    """Strips, one colour and radius per strip, for LINE_STRIP, LINE_LOOP and LINE_LIST."""
    strips: list[np.ndarray] = []
    colors: list[tuple] = []
    radii: list[float] = []
    for line in lines:
        pts = line.get("points") or []
        indices = line.get("indices") or []
        if indices:
            pts = [pts[i] for i in indices]
        if not pts:
            continue
        xy = np.array([apply_pose(line.get("pose"), p, dims) for p in pts], dtype=np.float64)
        kind = line.get("type", 0)
        color = line.get("color")
        if (not color or color.get("a", 1.0) == 0.0) and line.get("colors"):
            color = line["colors"][0]
        radius = _radius(float(line.get("thickness", 0.0)), bool(line.get("scale_invariant")))
        if kind == 2:  # LINE_LIST: segments 0-1, 2-3, ...
            pieces = [xy[i : i + 2] for i in range(0, len(xy) - 1, 2)]
        elif kind == 1 and len(xy) > 1:  # LINE_LOOP: close it
            pieces = [np.vstack([xy, xy[:1]])]
        else:
            pieces = [xy]
        for piece in pieces:
            strips.append(piece)
            colors.append(rgba(color))
            radii.append(radius)
    return strips, colors, radii


def arrows(
    prims: Sequence[Json], dims: int = 2
) -> tuple[np.ndarray, np.ndarray, list[tuple], list[float]]:
    """Origins and vectors: shaft + head length along the pose's rotated +x axis."""
    origins, vectors, colors, radii = [], [], [], []
    for a in prims:
        position, orientation = _pose_parts(a.get("pose"))
        length = float(a.get("shaft_length", 0.0)) + float(a.get("head_length", 0.0))
        origins.append(_position(position)[:dims])
        vectors.append(rotate(orientation, (length, 0.0, 0.0))[:dims])
        colors.append(rgba(a.get("color")))
        radii.append(0.5 * float(a.get("shaft_diameter", 0.0)))
    return _rows(origins, dims), _rows(vectors, dims), colors, radii


def spheres(prims: Sequence[Json], dims: int = 2) -> tuple[np.ndarray, list[float], list[tuple]]:
    """Centres and radii (size.x / 2) of sphere primitives."""
    centers = [_prim_position(s, dims) for s in prims]
    radii = [0.5 * float((s.get("size") or {}).get("x", 0.0)) for s in prims]
    return _rows(centers, dims), radii, [rgba(s.get("color")) for s in prims]


def cubes(prims: Sequence[Json]) -> tuple[list[np.ndarray], list[tuple]]:
    """Each cube as the closed outline of its (rotated) x-y rectangle (for 2D views)."""
    strips, colors = [], []
    for c in prims:
        size = c.get("size") or {}
        hx, hy = 0.5 * float(size.get("x", 0.0)), 0.5 * float(size.get("y", 0.0))
        corners = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy), (-hx, -hy)]
        pose = c.get("pose")
        strips.append(
            np.array([apply_pose(pose, {"x": x, "y": y}) for x, y in corners], dtype=np.float64)
        )
        colors.append(rgba(c.get("color")))
    return strips, colors


def boxes(prims: Sequence[Json]) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple]]:
    """Centres, half sizes and orientations (x, y, z, w) of cube primitives (3D views)."""
    centers, halves, quats = [], [], []
    for c in prims:
        position, orientation = _pose_parts(c.get("pose"))
        size = c.get("size") or {}
        centers.append(_position(position))
        halves.append(tuple(0.5 * float(size.get(k, 0.0)) for k in ("x", "y", "z")))
        quats.append(quat(orientation))
    colors = [rgba(c.get("color")) for c in prims]
    return _rows(centers, 3), _rows(halves, 3), _rows(quats, 4), colors


def cylinders(
    prims: Sequence[Json],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[tuple]]:
    """Centres, lengths (size.z), radii (size.x / 2) and orientations of cylinder primitives."""
    centers, lengths, radii, quats = [], [], [], []
    for c in prims:
        position, orientation = _pose_parts(c.get("pose"))
        size = c.get("size") or {}
        centers.append(_position(position))
        lengths.append(float(size.get("z", 0.0)))
        radii.append(0.5 * float(size.get("x", 0.0)))
        quats.append(quat(orientation))
    colors = [rgba(c.get("color")) for c in prims]
    return (
        _rows(centers, 3),
        np.asarray(lengths, float),
        np.asarray(radii, float),
        _rows(quats, 4),
        colors,
    )


def mesh(prims: Sequence[Json]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The triangle-list primitives of an entity as one mesh: vertex positions (n, 3), triangle
    indices (m, 3) and vertex colours (n, 4 bytes). Without indices every three vertices are a
    triangle; without per-vertex colours the primitive's colour is used."""
    positions, triangles, colors = [], [], []
    offset = 0
    for prim in prims:
        pts = prim.get("points") or []
        xyz = [apply_pose(prim.get("pose"), p, 3) for p in pts]
        index = [int(i) for i in prim.get("indices") or []] or list(range(len(xyz)))
        per_vertex = prim.get("colors") or []
        if len(per_vertex) == len(xyz):
            colors += [rgba(c) for c in per_vertex]
        else:
            colors += [rgba(prim.get("color"))] * len(xyz)
        positions += xyz
        triangles += [offset + i for i in index[: len(index) // 3 * 3]]
        offset += len(xyz)
    return (
        _rows(positions, 3),
        np.asarray(triangles, dtype=np.uint32).reshape(-1, 3),
        np.asarray(colors, dtype=np.uint8).reshape(-1, 4),
    )


def texts(prims: Sequence[Json], dims: int = 2) -> tuple[np.ndarray, list[str], list[tuple]]:
    return (
        _rows([_prim_position(t, dims) for t in prims], dims),
        [str(t.get("text", "")) for t in prims],
        [rgba(t.get("color")) for t in prims],
    )


def poses_xy(poses: Sequence[Json], dims: int = 2) -> np.ndarray:
    return _rows([_prim_position({"pose": p}, dims) for p in poses], dims)


def transform(tf: Json) -> tuple[str, str, tuple[float, float, float], tuple[float, ...]]:
    """(parent, child, translation, rotation (x, y, z, w)) of a Foxglove FrameTransform."""
    t = tf.get("translation") or _ORIGIN
    r = tf.get("rotation") or _IDENTITY
    return (
        str(tf.get("parent_frame_id", "")),
        str(tf.get("child_frame_id", "")),
        (float(t["x"]), float(t["y"]), float(t.get("z", 0.0))),
        quat(r),
    )


def _position(position: Json) -> tuple[float, float, float]:
    return float(position["x"]), float(position["y"]), float(position.get("z", 0.0))


def _prim_position(prim: Json, dims: int) -> tuple[float, ...]:
    position, _ = _pose_parts(prim.get("pose"))
    return _position(position)[:dims]


def _rows(rows: list, width: int) -> np.ndarray:
    return np.array(rows, dtype=np.float64).reshape(-1, width)


def leaves(data: Any, prefix: str = "") -> Iterator[tuple[str, float | int | bool | str]]:
    """(path, value) for every number, bool or string in `data`; dict keys and list indices
    joined by `/`. None is skipped, as are lists longer than MAX_LIST and Foxglove
    `timestamp` fields (the frame's log time already says when)."""
    if isinstance(data, int | float | str):
        yield prefix, data
    elif isinstance(data, Mapping):
        for key, value in data.items():
            if key == "timestamp":
                continue
            yield from leaves(value, f"{prefix}/{key}" if prefix else str(key))
    elif isinstance(data, list | tuple) and len(data) <= MAX_LIST:
        for i, value in enumerate(data):
            yield from leaves(value, f"{prefix}/{i}" if prefix else str(i))


def numeric_leaves(data: Any, prefix: str = "") -> Iterator[tuple[str, float]]:
    """(path, value) of the numbers and bools among `leaves(data)` (True -> 1.0)."""
    for path, value in leaves(data, prefix):
        if isinstance(value, int | float):  # bool is an int
            yield path, float(value)


def extent(kind: str, prims: Sequence[Json]) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) the primitives of `kind` cover in the plane (spheres with their radius,
    arrows with their tips), or None if they cover nothing."""
    pts: list[np.ndarray] = []
    if kind == "lines":
        pts = line_strips(prims)[0]
    elif kind == "cubes":
        pts = cubes(prims)[0]
    elif kind == "arrows":
        origins, vectors, _, _ = arrows(prims)
        pts = [origins, origins + vectors]
    elif kind in ("spheres", "cylinders"):
        centers, radii, _ = spheres(prims)
        r = np.asarray(radii, float)[:, None]
        pts = [centers - r, centers + r]
    elif kind == "texts":
        pts = [texts(prims)[0]]
    pts = [p for p in pts if len(p)]
    if not pts:
        return None
    xy = np.vstack(pts)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
