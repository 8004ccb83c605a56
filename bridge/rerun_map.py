"""Pure mappings from frame data to the arrays Rerun's 2D archetypes take (no Rerun calls).

Foxglove geometry is 3D; we draw the plane z = 0, so every point is posed, then its z dropped.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

Json = Mapping[str, Any]
MAX_LIST = 16  # longer lists are not plotted as scalars (a trajectory is not a time series)
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ORIGIN = {"x": 0.0, "y": 0.0, "z": 0.0}


def rotate(q: Json, v: Sequence[float]) -> tuple[float, float, float]:
    """Vector `v` rotated by unit quaternion `q` ({x, y, z, w})."""
    qx, qy, qz, qw = q["x"], q["y"], q["z"], q["w"]
    vx, vy, vz = v
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (qy * vz - qz * vy)
    ty = 2.0 * (qz * vx - qx * vz)
    tz = 2.0 * (qx * vy - qy * vx)
    return (
        vx + qw * tx + (qy * tz - qz * ty),
        vy + qw * ty + (qz * tx - qx * tz),
        vz + qw * tz + (qx * ty - qy * tx),
    )


def _pose_parts(pose: Json | None) -> tuple[Json, Json]:
    if not pose:
        return _ORIGIN, _IDENTITY
    return pose.get("position") or _ORIGIN, pose.get("orientation") or _IDENTITY


def apply_pose(pose: Json | None, point: Json) -> tuple[float, float]:
    """(x, y) of `point` given in the frame of `pose`."""
    position, orientation = _pose_parts(pose)
    x, y, _ = rotate(orientation, (point["x"], point["y"], point.get("z", 0.0)))
    return position["x"] + x, position["y"] + y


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


def line_strips(lines: Sequence[Json]) -> tuple[list[np.ndarray], list[tuple], list[float]]:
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
        xy = np.array([apply_pose(line.get("pose"), p) for p in pts], dtype=np.float64)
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


def arrows(prims: Sequence[Json]) -> tuple[np.ndarray, np.ndarray, list[tuple], list[float]]:
    """Origins and vectors: shaft + head length along the pose's rotated +x axis."""
    origins, vectors, colors, radii = [], [], [], []
    for a in prims:
        position, orientation = _pose_parts(a.get("pose"))
        length = float(a.get("shaft_length", 0.0)) + float(a.get("head_length", 0.0))
        dx, dy, _ = rotate(orientation, (length, 0.0, 0.0))
        origins.append((position["x"], position["y"]))
        vectors.append((dx, dy))
        colors.append(rgba(a.get("color")))
        radii.append(0.5 * float(a.get("shaft_diameter", 0.0)))
    return _xy(origins), _xy(vectors), colors, radii


def spheres(prims: Sequence[Json]) -> tuple[np.ndarray, list[float], list[tuple]]:
    """Centres and radii (size.x / 2) of sphere primitives."""
    centers = [_position_xy(s) for s in prims]
    radii = [0.5 * float((s.get("size") or {}).get("x", 0.0)) for s in prims]
    return _xy(centers), radii, [rgba(s.get("color")) for s in prims]


def cubes(prims: Sequence[Json]) -> tuple[list[np.ndarray], list[tuple]]:
    """Each cube as the closed outline of its (rotated) x-y rectangle."""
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


def texts(prims: Sequence[Json]) -> tuple[np.ndarray, list[str], list[tuple]]:
    return (
        _xy([_position_xy(t) for t in prims]),
        [str(t.get("text", "")) for t in prims],
        [rgba(t.get("color")) for t in prims],
    )


def poses_xy(poses: Sequence[Json]) -> np.ndarray:
    return _xy([_position_xy({"pose": p}) for p in poses])


def _position_xy(prim: Json) -> tuple[float, float]:
    position, _ = _pose_parts(prim.get("pose"))
    return position["x"], position["y"]


def _xy(rows: list) -> np.ndarray:
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def numeric_leaves(data: Any, prefix: str = "") -> Iterator[tuple[str, float]]:
    """(path, value) for every number or bool in `data`; dict keys and list indices joined by `/`.

    Strings and None are skipped, as are lists longer than MAX_LIST and Foxglove `timestamp`
    fields (the frame's log time already says when).
    """
    if isinstance(data, int | float):  # bool is an int: True -> 1.0
        yield prefix, float(data)
    elif isinstance(data, Mapping):
        for key, value in data.items():
            if key == "timestamp":
                continue
            yield from numeric_leaves(value, f"{prefix}/{key}" if prefix else str(key))
    elif isinstance(data, list | tuple) and len(data) <= MAX_LIST:
        for i, value in enumerate(data):
            yield from numeric_leaves(value, f"{prefix}/{i}" if prefix else str(i))
