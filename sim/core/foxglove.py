"""Builders for complete Foxglove messages, in the plane z = 0 or in 3D.

Foxglove's JSON Schemas require every field, so hand-written dicts are easy to get wrong; these
fill the defaults. Positions are (x, y) or (x, y, z) in metres; orientations a yaw about +z
(radians) for planar scenes or a unit quaternion (x, y, z, w) in 3D; colours RGBA in [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

from sim.core.transforms import quat_between

Json = dict[str, Any]
XY = Sequence[float]  # (x, y) or (x, y, z)
Quat = Sequence[float]  # (x, y, z, w)

LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2
LOG_LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def time(ns: int) -> Json:
    """Foxglove `time` from integer nanoseconds."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def color(r: float, g: float, b: float, a: float = 1.0) -> Json:
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def point(p: XY) -> Json:
    """A Foxglove Point3 / Vector3 from (x, y) (z = 0) or (x, y, z)."""
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2]) if len(p) > 2 else 0.0}


def pose(xy: XY = (0.0, 0.0), yaw: float = 0.0) -> Json:
    """Pose at (x, y, 0) (or (x, y, z)) rotated by `yaw` about +z."""
    half = 0.5 * float(yaw)
    return {
        "position": point(xy),
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
    }


def pose3(position: XY, orientation: Quat = (0.0, 0.0, 0.0, 1.0)) -> Json:
    """Pose at a 3D position with a unit quaternion (x, y, z, w)."""
    qx, qy, qz, qw = (float(c) for c in orientation)
    return {"position": point(position), "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


def line(
    points: Iterable[XY],
    *,
    rgba: Json,
    thickness: float = 0.005,
    kind: int = LINE_STRIP,
    scale_invariant: bool = False,
) -> Json:
    """A LinePrimitive through `points` (strip, loop or list of segment pairs)."""
    return {
        "type": kind,
        "pose": pose(),
        "thickness": float(thickness),
        "scale_invariant": scale_invariant,
        "points": [point(p) for p in points],
        "color": rgba,
        "colors": [],
        "indices": [],
    }


def arrow(
    tail: XY,
    direction: XY,
    *,
    rgba: Json,
    shaft_diameter: float = 0.004,
    head_fraction: float = 0.25,
) -> Json:
    """An ArrowPrimitive from `tail` along `direction` (2D or 3D); its length is |direction|."""
    if len(direction) > 2:
        vec = [float(c) for c in direction]
        length = math.sqrt(sum(c * c for c in vec))
        where = pose3(tail, quat_between((1.0, 0.0, 0.0), vec) if length > 0 else (0, 0, 0, 1))
    else:
        dx, dy = float(direction[0]), float(direction[1])
        length = math.hypot(dx, dy)
        where = pose(tail, math.atan2(dy, dx))
    head = head_fraction * length
    return {
        "pose": where,
        "shaft_length": length - head,
        "shaft_diameter": float(shaft_diameter),
        "head_length": head,
        "head_diameter": 2.5 * float(shaft_diameter),
        "color": rgba,
    }


def sphere(center: XY, radius: float, *, rgba: Json) -> Json:
    d = 2.0 * float(radius)
    return {"pose": pose(center), "size": {"x": d, "y": d, "z": d}, "color": rgba}


def cube(
    center: XY,
    size: XY,
    *,
    rgba: Json,
    yaw: float = 0.0,
    depth: float = 0.01,
    orientation: Quat | None = None,
) -> Json:
    """A CubePrimitive of `size` (x, y) `depth` thick in z, or of a 3D `size` (x, y, z),
    centred at `center`, turned by `yaw` or by a quaternion `orientation`."""
    where = pose3(center, orientation) if orientation is not None else pose(center, yaw)
    z = float(size[2]) if len(size) > 2 else float(depth)
    return {
        "pose": where,
        "size": {"x": float(size[0]), "y": float(size[1]), "z": z},
        "color": rgba,
    }


def cylinder(
    center: XY, radius: float, length: float, *, rgba: Json, orientation: Quat = (0, 0, 0, 1)
) -> Json:
    """A CylinderPrimitive: its axis is the pose's z axis (a wheel: turn z onto the axle)."""
    d = 2.0 * float(radius)
    return {
        "pose": pose3(center, orientation),
        "size": {"x": d, "y": d, "z": float(length)},
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": rgba,
    }


def triangles(
    points: Iterable[XY],
    indices: Iterable[int] = (),
    *,
    rgba: Json,
    colors: Iterable[Json] = (),
) -> Json:
    """A TriangleListPrimitive: vertices, and with `indices` three per triangle into them
    (a heightmap as a mesh); `colors` one per vertex, else the one `rgba`."""
    return {
        "pose": pose3((0.0, 0.0, 0.0)),
        "points": [point(p) for p in points],
        "color": rgba,
        "colors": list(colors),
        "indices": [int(i) for i in indices],
    }


def text(at: XY, value: str, *, rgba: Json, font_size: float = 12.0) -> Json:
    return {
        "pose": pose(at),
        "billboard": True,
        "font_size": float(font_size),
        "scale_invariant": True,
        "color": rgba,
        "text": value,
    }


def entity(
    entity_id: str,
    log_time_ns: int,
    *,
    frame_id: str = "world",
    lines: Iterable[Json] = (),
    arrows: Iterable[Json] = (),
    spheres: Iterable[Json] = (),
    cubes: Iterable[Json] = (),
    texts: Iterable[Json] = (),
    cylinders: Iterable[Json] = (),
    triangles: Iterable[Json] = (),
    metadata: dict[str, str] | None = None,
) -> Json:
    """A complete SceneEntity; it stays until replaced (zero lifetime)."""
    return {
        "timestamp": time(log_time_ns),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in (metadata or {}).items()],
        "arrows": list(arrows),
        "cubes": list(cubes),
        "spheres": list(spheres),
        "cylinders": list(cylinders),
        "lines": list(lines),
        "triangles": list(triangles),
        "texts": list(texts),
        "models": [],
    }


def scene_update(
    entities: Iterable[Json], deleted_ids: Iterable[str] = (), log_time_ns: int = 0
) -> Json:
    """A SceneUpdate; `deleted_ids` become MATCHING_ID deletions at `log_time_ns`."""
    deletions = [{"timestamp": time(log_time_ns), "type": 0, "id": i} for i in deleted_ids]
    return {"deletions": deletions, "entities": list(entities)}


def frame_transform(
    log_time_ns: int, parent: str, child: str, translation: XY, rotation: Quat = (0, 0, 0, 1)
) -> Json:
    """A FrameTransform: the pose of frame `child` in frame `parent`."""
    qx, qy, qz, qw = (float(c) for c in rotation)
    return {
        "timestamp": time(log_time_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": point(translation),
        "rotation": {"x": qx, "y": qy, "z": qz, "w": qw},
    }


def frame_transforms(transforms: Iterable[Json]) -> Json:
    """A FrameTransforms message (Foxglove's 3D panel follows a frame through these)."""
    return {"transforms": list(transforms)}


def log(log_time_ns: int, message: str, *, level: str = "info", name: str = "cosim") -> Json:
    """A foxglove.Log message."""
    return {
        "timestamp": time(log_time_ns),
        "level": LOG_LEVELS[level],
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    }
