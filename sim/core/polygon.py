"""Planar polygons: construction from shape parameters, validation, mass properties, boundary
sampling and arc positions, signed distances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon


def rectangle(width: float, height: float) -> np.ndarray:
    """Counter-clockwise rectangle centred at the origin."""
    w, h = width / 2, height / 2
    return np.array([[-w, -h], [w, -h], [w, h], [-w, h]], dtype=float)


def star(points: int, r_outer: float, r_inner: float) -> np.ndarray:
    """Counter-clockwise star with `points` tips, first tip on +y."""
    k = np.arange(2 * points)
    ang = np.pi / 2 + k * np.pi / points
    r = np.where(k % 2 == 0, r_outer, r_inner)
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def ellipse(a: float, b: float, segments: int) -> np.ndarray:
    """Counter-clockwise polygon inscribed in an ellipse with semi-axes a (x) and b (y)."""
    ang = 2 * np.pi * np.arange(segments) / segments
    return np.column_stack([a * np.cos(ang), b * np.sin(ang)])


def signed_area(vertices: np.ndarray) -> float:
    """Shoelace area; positive for counter-clockwise vertex order."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def polygon_problem(vertices: np.ndarray) -> str | None:
    """Why a vertex list is not a usable object outline, or None if it is."""
    if len(vertices) < 3:
        return "needs at least 3 vertices"
    if not np.all(np.isfinite(vertices)):
        return "vertices must be finite numbers"
    seg = np.roll(vertices, -1, axis=0) - vertices
    if np.any(np.linalg.norm(seg, axis=1) <= 1e-12):
        return "has repeated consecutive vertices"
    centred = vertices - vertices.mean(axis=0)
    if np.linalg.matrix_rank(centred, tol=1e-12 * float(np.abs(centred).max())) < 2:
        return "has zero area (collinear vertices)"
    if not Polygon(vertices).is_valid:
        return "is self-intersecting"
    area = signed_area(vertices)
    if area < 0:
        return "is clockwise; list the vertices counter-clockwise"
    return None


def centroid(vertices: np.ndarray) -> np.ndarray:
    """Area centroid (centre of gravity of a uniform plate)."""
    c = Polygon(vertices).centroid
    return np.array([c.x, c.y])


@dataclass(frozen=True)
class Boundary:
    """Candidate contact points on a polygon, none at a vertex.

    `points` (n, 2) and inward unit `normals` (n, 2); `edge` (n,) the index of the edge
    (vertex i to i+1) each lies on, and `s` (n,) its arc-length position along that edge.
    """

    points: np.ndarray
    normals: np.ndarray
    edge: np.ndarray
    s: np.ndarray

    @property
    def n(self) -> int:
        return len(self.points)


def edge_frames(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per edge: start vertex, unit direction, length (inward normal: direction turned left)."""
    start = vertices
    vec = np.roll(vertices, -1, axis=0) - vertices
    length = np.linalg.norm(vec, axis=1)
    return start, vec / length[:, None], length


def inward_normals(directions: np.ndarray) -> np.ndarray:
    """For a counter-clockwise polygon the interior lies to the left of each edge."""
    return np.column_stack([-directions[:, 1], directions[:, 0]])


#: a vertex whose edges turn by more than this (either way) is a corner a fingertip keeps off
SHARP_CORNER_RAD = np.deg2rad(30.0)


def corner_clearance(vertices: np.ndarray, clearance: float) -> np.ndarray:
    """Per vertex, how far contacts stay from it: `clearance` at sharp corners, 0 where the
    outline is nearly straight (a polygonised ellipse), so round objects keep their candidates."""
    _, direction, _ = edge_frames(vertices)
    before = np.roll(direction, 1, axis=0)
    cross = before[:, 0] * direction[:, 1] - before[:, 1] * direction[:, 0]
    turn = np.abs(np.arctan2(cross, np.sum(before * direction, axis=1)))
    return np.where(turn > SHARP_CORNER_RAD, clearance, 0.0)


def usable_span(vertices: np.ndarray, clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """Per edge, the arc-length interval [lo, hi] where a fingertip of radius `clearance` sits
    fully on the edge, clear of sharp corners (hi < lo: no room on that edge)."""
    _, _, length = edge_frames(vertices)
    keep = corner_clearance(vertices, clearance)
    return keep, length - np.roll(keep, -1)


def sample_boundary(vertices: np.ndarray, n: int, clearance: float = 0.0) -> Boundary:
    """n points spread by arc length over the usable part of each edge (see `usable_span`),
    each edge getting its share (largest remainder) at the midpoints of equal sub-segments, so
    no point falls on a vertex."""
    start, direction, _ = edge_frames(vertices)
    lo, hi = usable_span(vertices, clearance)
    usable = np.maximum(hi - lo, 0.0)
    if usable.sum() <= 0.0:
        raise ValueError(f"no edge is longer than twice the corner clearance {clearance:g} m")
    share = n * usable / usable.sum()
    counts = np.floor(share).astype(int)
    rest = n - counts.sum()
    order = np.argsort(-(share - counts), kind="stable")
    counts[order[:rest]] += 1
    edge = np.repeat(np.arange(len(vertices)), counts)
    j = np.concatenate([np.arange(c) for c in counts]) if n else np.zeros(0)
    s = lo[edge] + (j + 0.5) / counts[edge] * usable[edge]
    points = start[edge] + s[:, None] * direction[edge]
    normals = inward_normals(direction)[edge]
    return Boundary(points=points, normals=normals, edge=edge, s=s)


def perimeter(vertices: np.ndarray) -> float:
    """Total edge length."""
    return float(np.sum(np.linalg.norm(np.roll(vertices, -1, axis=0) - vertices, axis=1)))


def as_polygon(vertices: np.ndarray) -> shapely.Polygon:
    """A shapely polygon of the outline."""
    return Polygon(vertices)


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
    start, direction, length = edge_frames(vertices)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = np.asarray(fractions, float) % 1.0 * cum[-1]
    edge = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(vertices) - 1)
    pts = start[edge] + (s - cum[edge])[:, None] * direction[edge]
    return pts, inward_normals(direction)[edge]


def arc_fraction(vertices: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Arc-length fraction of the boundary point nearest each point (inverse of arc_points)."""
    start, direction, length = edge_frames(vertices)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    rel = np.atleast_2d(points)[:, None, :] - start
    s = np.clip(np.sum(rel * direction, -1), 0.0, length)
    q = start + s[..., None] * direction
    e = np.argmin(np.linalg.norm(np.atleast_2d(points)[:, None, :] - q, axis=-1), axis=1)
    return (cum[e] + s[np.arange(len(e)), e]) / cum[-1]


def area_and_polar_moment(vertices: np.ndarray) -> tuple[float, float]:
    """Signed area and polar second moment of area about the origin of a polygon (a uniform
    plate's inertia about the origin is mass x moment / area)."""
    v = np.asarray(vertices, float)
    w = np.roll(v, -1, axis=0)
    c = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    area = 0.5 * float(np.sum(c))
    j = float(np.sum(c * np.sum(v * v + v * w + w * w, axis=1))) / 12.0
    return area, j
