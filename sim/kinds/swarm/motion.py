"""The prescribed motions of the swarm kinds' object and obstacles (lines, circles, waypoint
loops)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class PathMotion:
    """Position and velocity at time t of a prescribed planar motion (object or obstacle)."""

    def __init__(self, kind: str, start: np.ndarray, **kw: object):
        self.kind = kind
        self.start = np.asarray(start, float)
        self.kw = kw
        if kind == "circle":
            c = np.asarray(kw["center"], float)
            self.center = c
            self.radius = float(np.linalg.norm(self.start - c))
            self.phase = math.atan2(self.start[1] - c[1], self.start[0] - c[0])
            self.omega = float(kw["speed"]) / self.radius if self.radius > 0 else 0.0
        elif kind == "waypoints":
            pts = np.vstack([self.start, np.asarray(kw["points"], float)])
            if kw.get("loop", True):
                pts = np.vstack([pts, self.start])
            self.points = pts
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            self.cum = np.concatenate([[0.0], np.cumsum(seg)])
            self.speed = float(kw["speed"])
            self.loop = bool(kw.get("loop", True))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) at time t."""
        if self.kind == "line":
            v = np.asarray(self.kw["velocity"], float)
            return self.start + v * t, v
        if self.kind == "circle":
            a = self.phase + self.omega * t
            e = np.array([math.cos(a), math.sin(a)])
            tan = np.array([-e[1], e[0]])
            return self.center + self.radius * e, self.radius * self.omega * tan
        if self.kind == "waypoints":
            total = self.cum[-1]
            if total <= 0:
                return self.start.copy(), np.zeros(2)
            s = self.speed * t
            if self.loop:
                s %= total
            elif s >= total:
                return self.points[-1].copy(), np.zeros(2)
            i = min(int(np.searchsorted(self.cum, s, side="right")) - 1, len(self.cum) - 2)
            d = self.points[i + 1] - self.points[i]
            u = d / max(float(np.linalg.norm(d)), 1e-12)
            return self.points[i] + u * (s - self.cum[i]), u * self.speed
        return self.start.copy(), np.zeros(2)


def orbit(center: np.ndarray, radius: float, speed: float, phase: float) -> PathMotion:
    """A disc on a circle (standing still when radius or speed is 0)."""
    c = np.asarray(center, float)
    start = c + radius * np.array([math.cos(phase), math.sin(phase)])
    if radius <= 0 or speed == 0:
        return PathMotion("still", start)
    return PathMotion("circle", start, center=c, speed=speed)


def distance_to_path(p: np.ndarray, path: np.ndarray) -> float:
    """Distance from p to a polyline (or to its only point)."""
    if len(path) == 1:
        return float(np.linalg.norm(p - path[0]))
    a, b = path[:-1], path[1:]
    d = b - a
    s = np.clip(np.sum((p - a) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-300), 0, 1)
    return float(np.min(np.linalg.norm(a + s[:, None] * d - p, axis=1)))


def obstacle_motion(ob: Any) -> PathMotion:
    """An obstacle's prescribed motion: its circle, or its waypoint loop."""
    if ob.waypoints is not None:
        return PathMotion(
            "waypoints",
            np.asarray(ob.center, float),
            points=ob.waypoints,
            speed=abs(ob.speed),
            loop=True,
        )
    return orbit(np.asarray(ob.center), ob.orbit, ob.speed, ob.phase)


def object_motion(config: Any) -> PathMotion:
    tr = config.object.trajectory
    start = np.asarray(config.object.start[:2], float)
    kw = tr.model_dump(exclude={"type"})
    return PathMotion(tr.type, start, **kw)
