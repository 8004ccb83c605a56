"""Builders for complete Foxglove messages in the plane z = 0.

Foxglove's JSON Schemas require every field, so hand-written dicts are easy to get wrong; these
fill the defaults. Positions are (x, y) in metres, angles (yaw about +z) in radians, colours
RGBA in [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

Json = dict[str, Any]
XY = Sequence[float]

LINE_STRIP, LINE_LOOP, LINE_LIST = 0, 1, 2
LOG_LEVELS = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}


def time(ns: int) -> Json:
    """Foxglove `time` from integer nanoseconds."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def color(r: float, g: float, b: float, a: float = 1.0) -> Json:
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def pose(xy: XY = (0.0, 0.0), yaw: float = 0.0) -> Json:
    """Pose at (x, y, 0) rotated by `yaw` about +z."""
    half = 0.5 * float(yaw)
    return {
        "position": {"x": float(xy[0]), "y": float(xy[1]), "z": 0.0},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
    }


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
        "points": [{"x": float(p[0]), "y": float(p[1]), "z": 0.0} for p in points],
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
    """An ArrowPrimitive from `tail` along `direction`; its total length is |direction|."""
    dx, dy = float(direction[0]), float(direction[1])
    length = math.hypot(dx, dy)
    head = head_fraction * length
    return {
        "pose": pose(tail, math.atan2(dy, dx)),
        "shaft_length": length - head,
        "shaft_diameter": float(shaft_diameter),
        "head_length": head,
        "head_diameter": 2.5 * float(shaft_diameter),
        "color": rgba,
    }


def sphere(center: XY, radius: float, *, rgba: Json) -> Json:
    d = 2.0 * float(radius)
    return {"pose": pose(center), "size": {"x": d, "y": d, "z": d}, "color": rgba}


def cube(center: XY, size: XY, *, rgba: Json, yaw: float = 0.0, depth: float = 0.01) -> Json:
    """A CubePrimitive of `size` (x, y) centred at `center`, `depth` thick in z."""
    return {
        "pose": pose(center, yaw),
        "size": {"x": float(size[0]), "y": float(size[1]), "z": float(depth)},
        "color": rgba,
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
        "cylinders": [],
        "lines": list(lines),
        "triangles": [],
        "texts": list(texts),
        "models": [],
    }


def scene_update(
    entities: Iterable[Json], deleted_ids: Iterable[str] = (), log_time_ns: int = 0
) -> Json:
    """A SceneUpdate; `deleted_ids` become MATCHING_ID deletions at `log_time_ns`."""
    deletions = [{"timestamp": time(log_time_ns), "type": 0, "id": i} for i in deleted_ids]
    return {"deletions": deletions, "entities": list(entities)}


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
