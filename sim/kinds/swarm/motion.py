"""Plane geometry the swarm kinds share: poses, signed distances to a polygon, arc places,
and the prescribed motions of the object and the obstacles."""

from __future__ import annotations

import math

import numpy as np

from sim.core import polygon as geometry


def rot(theta: float) -> np.ndarray:
    """2x2 rotation matrix."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def wrap(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def to_world(pose: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Object-frame points (..., 2) to world for an object pose (x, y, theta)."""
    return pts @ rot(float(pose[2])).T + np.asarray(pose[:2])


class Outline:
    """A polygon prepared for fast signed distances (the planner asks many times a step)."""

    def __init__(self, vertices: np.ndarray):
        self.a = np.asarray(vertices, float)
        self.b = np.roll(self.a, -1, axis=0)
        self.d = self.b - self.a
        self.dd = np.sum(self.d * self.d, -1)
        self.dy = self.b[:, 1] - self.a[:, 1]
        self.slope = np.divide(
            self.d[:, 0], self.dy, out=np.zeros_like(self.dy), where=self.dy != 0
        )

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """> 0 outside, < 0 inside; points (m, 2)."""
        p = np.atleast_2d(points)
        rel = p[:, None, :] - self.a
        s = np.minimum(np.maximum(np.sum(rel * self.d, -1) / self.dd, 0.0), 1.0)
        gap = rel - s[..., None] * self.d
        dist = np.sqrt(np.min(np.sum(gap * gap, -1), axis=1))
        y = p[:, None, 1]
        crosses = (self.a[:, 1] > y) != (self.b[:, 1] > y)
        x_int = self.a[:, 0] + (y - self.a[:, 1]) * self.slope
        inside = np.sum(crosses & (p[:, None, 0] < x_int), axis=1) % 2 == 1
        return np.where(inside, -dist, dist)


def signed_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance of points (m, 2) to a polygon (n, 2): > 0 outside, < 0 inside.

    Why: robot-object gaps (capture test, interpenetration check) and the planner's "is the
    straight way blocked by the object" test all need it, for any simple polygon.
    """
    return Outline(vertices).signed_distance(points)


def arc_points(vertices: np.ndarray, fractions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Boundary points and inward normals at arc-length fractions in [0, 1) from vertex 0."""
    start, direction, length = geometry.edge_frames(vertices)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = np.asarray(fractions, float) % 1.0 * cum[-1]
    edge = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(vertices) - 1)
    pts = start[edge] + (s - cum[edge])[:, None] * direction[edge]
    return pts, geometry.inward_normals(direction)[edge]


def arc_fraction(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Arc-length fraction of the boundary point nearest each point (inverse of arc_points)."""
    start, direction, length = geometry.edge_frames(vertices)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    rel = np.atleast_2d(points)[:, None, :] - start
    s = np.clip(np.sum(rel * direction, -1), 0.0, length)
    q = start + s[..., None] * direction
    e = np.argmin(np.linalg.norm(np.atleast_2d(points)[:, None, :] - q, axis=-1), axis=1)
    return (cum[e] + s[np.arange(len(e)), e]) / cum[-1]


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
