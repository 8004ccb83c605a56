"""Planar polygons: construction from shape parameters, validation, boundary sampling."""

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
