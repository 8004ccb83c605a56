"""Grasp quality and closure measures, vectorised over whole populations of grasps.

Every function takes contact points P (pop, k, 2) and inward unit normals N (pop, k, 2) in the
object frame, with the centre of gravity `c`, and returns one value per grasp.
"""

from __future__ import annotations

import itertools

import numpy as np
import shapely
from scipy.optimize import linprog

from sim.core.transforms import cross2


def moments(P: np.ndarray, N: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Moment about c of a unit force along each normal (pop, k); > 0 counter-clockwise."""
    return cross2(P - c, N)


def force_line_angles(P: np.ndarray, N: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Angle between each contact normal and the line from the contact to c (pop, k)."""
    r = c - P
    return np.arctan2(np.abs(cross2(r, N)), np.sum(N * r, axis=-1))


def contact_polygon_area(P: np.ndarray) -> np.ndarray:
    """|shoelace area| of the contacts taken in boundary order (pop,)."""
    x, y = P[..., 0], P[..., 1]
    return 0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=-1) - np.roll(x, -1, axis=-1) * y, -1))


def min_pairwise_distance(P: np.ndarray) -> np.ndarray:
    """Smallest distance between two contacts of a grasp (pop,)."""
    d = np.linalg.norm(P[:, :, None, :] - P[:, None, :, :], axis=-1)
    k = P.shape[1]
    d[:, np.arange(k), np.arange(k)] = np.inf
    return d.min(axis=(1, 2))


def largest_normal_gap(N: np.ndarray) -> np.ndarray:
    """Largest angular gap between consecutive directions (pop,).

    A translation d is blocked by a frictionless finger when d . n < 0; all directions are
    blocked (accessibility angle zero) exactly when the normals leave no gap of pi or more.
    With friction, pass the cone edges instead: a cone blocks d when d . e < 0 for an edge.
    """
    ang = np.sort(np.arctan2(N[..., 1], N[..., 0]), axis=-1)
    gaps = np.diff(ang, axis=-1, append=ang[..., :1] + 2 * np.pi)
    return gaps.max(axis=-1)


def accessibility_angle(N: np.ndarray) -> np.ndarray:
    """Angular width of the cone of free translation directions (0 when none is free)."""
    return np.maximum(largest_normal_gap(N) - np.pi, 0.0)


def wrenches(P: np.ndarray, N: np.ndarray, c: np.ndarray, scale: float) -> np.ndarray:
    """Unit-force wrenches (fx, fy, tau/scale) of contact directions N at P (pop, m, 3)."""
    return np.concatenate([N, moments(P, N, c)[..., None] / scale], axis=-1)


def friction_edges(N: np.ndarray, mu: float) -> np.ndarray:
    """The two edges of each friction cone as unit vectors (pop, 2k, 2), interleaved."""
    alpha = np.arctan(mu)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.stack([-N[..., 1], N[..., 0]], axis=-1)
    left = ca * N + sa * T
    right = ca * N - sa * T
    return np.stack([left, right], axis=-2).reshape(N.shape[0], -1, 2)


def closure_margin(W: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Largest 'escape score' of a wrench set (pop,); the set positively spans R^3 (closure)
    exactly when this is negative.

    The candidates v = w_a x w_b (both signs) contain an extreme ray of the cone
    {v : v . w_j >= 0 for all j} whenever that cone is not just {0}; a v with min_j v . w_j >= 0
    is a twist the contacts cannot resist. A rank-deficient set scores >= 0 too.
    """
    Wn = W / np.linalg.norm(W, axis=-1, keepdims=True)
    pairs = np.array(list(itertools.combinations(range(W.shape[1]), 2)))
    V = np.cross(Wn[:, pairs[:, 0]], Wn[:, pairs[:, 1]])  # (pop, p, 3)
    norm = np.linalg.norm(V, axis=-1, keepdims=True)
    valid = norm[..., 0] > 1e-9
    V = np.where(valid[..., None], V / np.maximum(norm, 1e-300), 0.0)
    dots = np.einsum("pvc,pmc->pvm", V, Wn)
    score_pos = dots.min(axis=-1)
    score_neg = (-dots).min(axis=-1)
    score = np.where(valid, np.maximum(score_pos, score_neg), -np.inf)
    best = score.max(axis=-1)
    # no independent pair at all: everything collinear, certainly not closure
    return np.where(np.isfinite(best), best, 1.0) + tol


def balance(m: np.ndarray, tol: float) -> np.ndarray:
    """|N_cw - N_ccw|: fingers with clockwise against counter-clockwise moments (pop,)."""
    return np.abs(np.sum(m > tol, axis=-1) - np.sum(m < -tol, axis=-1)).astype(float)


def cone_intersection(
    P: np.ndarray, N: np.ndarray, mu: float, outline: shapely.Polygon, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """Area (pop,) and centroid (pop, 2) of the region where all friction cones overlap inside
    the object (NaN centroid where empty). Vectorised through shapely's array functions."""
    E = friction_edges(N, mu).reshape(N.shape[0], N.shape[1], 2, 2)
    tri = np.stack([P, P + reach * E[:, :, 0], P + reach * E[:, :, 1], P], axis=2)
    cones = shapely.polygons(tri.reshape(-1, 4, 2)).reshape(N.shape[0], N.shape[1])
    region = np.full(N.shape[0], outline, dtype=object)
    for j in range(N.shape[1]):
        region = shapely.intersection(region, cones[:, j])
    area = shapely.area(region)
    cent = shapely.centroid(region)
    xy = np.full((N.shape[0], 2), np.nan)
    ok = area > 0
    if ok.any():
        xy[ok] = shapely.get_coordinates(cent[ok])
    return area, xy


def positive_null_vector(W: np.ndarray) -> np.ndarray | None:
    """lam >= 1 with W lam = 0 (an LP), or None when the wrenches are not in closure; the
    refinements start their closure multipliers from it."""
    n = W.shape[1]
    res = linprog(
        np.ones(n), A_eq=W, b_eq=np.zeros(W.shape[0]), bounds=[(1, None)] * n, method="highs"
    )
    return np.minimum(res.x, 1e3) if res.success else None
