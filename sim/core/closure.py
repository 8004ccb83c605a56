"""Grasp quality and closure measures, vectorised over whole populations of grasps.

Every function takes contact points P (pop, k, 2) and inward unit normals N (pop, k, 2) in the
object frame, with the centre of gravity `c`, and returns one value per grasp.
"""

from __future__ import annotations

import numpy as np
import shapely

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
    i, j = np.triu_indices(P.shape[1], 1)
    D = P[:, i] - P[:, j]  # each pair once, not the k x k matrix
    return np.sqrt((D[..., 0] ** 2 + D[..., 1] ** 2).min(axis=1))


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

    Arrays are laid out (component, wrench or pair, grasp) so that every reduction runs over a
    short leading axis with the population contiguous (numpy is slow reducing a trailing axis
    of 3 or 4); this is the hot spot of the exact enumeration.
    """
    w = np.moveaxis(np.asarray(W, dtype=float), -1, 0)  # (3, pop, m)
    w = w / np.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
    w = np.ascontiguousarray(np.moveaxis(w, -1, 1))  # (3, m, pop)
    m = w.shape[1]
    i, j = np.triu_indices(m, 1)
    a, b = w[:, i], w[:, j]  # (3, pairs, pop)
    v = np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    norm = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    valid = norm > 1e-9
    v = v * np.where(valid, 1.0 / np.maximum(norm, 1e-300), 0.0)
    lo = hi = v[0] * w[0, 0] + v[1] * w[1, 0] + v[2] * w[2, 0]
    for q in range(1, m):
        d = v[0] * w[0, q] + v[1] * w[1, q] + v[2] * w[2, q]
        lo, hi = np.minimum(lo, d), np.maximum(hi, d)
    score = np.where(valid, np.maximum(lo, -hi), -np.inf)  # best of v and -v
    best = score.max(axis=0)
    # no independent pair at all: everything collinear, certainly not closure
    return np.where(np.isfinite(best), best, 1.0) + tol


def balance(m: np.ndarray, tol: float) -> np.ndarray:
    """|N_cw - N_ccw|: fingers with clockwise against counter-clockwise moments (pop,)."""
    return np.abs(np.sum(m > tol, axis=-1) - np.sum(m < -tol, axis=-1)).astype(float)


def cone_intersection(
    P: np.ndarray, N: np.ndarray, mu: float, outline: shapely.Polygon, reach: float
) -> tuple[np.ndarray, np.ndarray]:
    """Area (pop,) and centroid (pop, 2) of the region where all friction cones overlap inside
    the object (NaN centroid where empty).

    Each cone is the triangle (P, P + reach e_left, P + reach e_right); the outline (convex or
    not) is clipped by the three half-planes of every triangle (Sutherland-Hodgman, vectorised
    over the population): the same region as shapely's overlay, eight times faster, and the
    shoelace area and centroid are exact for the degenerate edges clipping a concave outline
    can leave.
    """
    pop, k, _ = P.shape
    E = friction_edges(N, mu).reshape(pop, k, 2, 2)
    V = np.asarray(outline.exterior.coords, dtype=float)[:-1]
    Q = np.broadcast_to(V, (pop, *V.shape)).copy()
    count = np.full(pop, len(V))
    for i in range(k):
        a, b, c = P[:, i], P[:, i] + reach * E[:, i, 0], P[:, i] + reach * E[:, i, 1]
        side = np.sign(cross2(b - a, c - a))[:, None]  # the inside is left of each edge x side
        for start, end in ((a, b), (b, c), (c, a)):
            Q, count = clip_half_plane(Q, count, start, side * (end - start))
    area, xy = polygon_area_centroid(Q, count)
    xy[~(area > 0)] = np.nan
    return area, xy


def clip_half_plane(
    Q: np.ndarray, count: np.ndarray, a: np.ndarray, d: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Polygons Q (pop, M, 2) of `count` (pop,) vertices clipped to cross(d, x - a) >= 0, with
    a point a and direction d (pop, 2) per polygon; returns the new vertices and counts."""
    pop, M, _ = Q.shape
    j = np.arange(M)[None]
    valid = j < count[:, None]
    nxt = np.where(j + 1 < count[:, None], j + 1, 0)
    Qn = np.take_along_axis(Q, nxt[..., None], axis=1)
    f = d[:, None, 0] * (Q[..., 1] - a[:, None, 1]) - d[:, None, 1] * (Q[..., 0] - a[:, None, 0])
    f_next = np.take_along_axis(f, nxt, axis=1)
    inside = (f >= 0) & valid
    crosses = ((f >= 0) != (f_next >= 0)) & valid
    t = np.where(crosses, f / np.where(crosses, f - f_next, 1.0), 0.0)
    # each vertex gives itself if inside, then the crossing of its edge if there is one
    emitted = inside.astype(np.intp) + crosses
    offset = np.cumsum(emitted, axis=1) - emitted
    new_count = emitted.sum(axis=1)
    out = np.zeros((pop, max(int(new_count.max(initial=0)), 1), 2))
    r, col = np.nonzero(inside)
    out[r, offset[r, col]] = Q[r, col]
    r, col = np.nonzero(crosses)
    out[r, offset[r, col] + inside[r, col]] = Q[r, col] + t[r, col, None] * (Qn[r, col] - Q[r, col])
    return out, new_count


def polygon_area_centroid(Q: np.ndarray, count: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|area| (pop,) and centroid (pop, 2; NaN where the area is zero) of polygons Q (pop, M, 2)
    with `count` vertices each, by the shoelace formula."""
    j = np.arange(Q.shape[1])[None]
    nxt = np.where(j + 1 < count[:, None], j + 1, 0)
    Qn = np.take_along_axis(Q, nxt[..., None], axis=1)
    cr = np.where(j < count[:, None], cross2(Q, Qn), 0.0)
    area = 0.5 * cr.sum(axis=1)
    moment = ((Q + Qn) * cr[..., None]).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        xy = moment / (6.0 * area[:, None])
    return np.abs(area), xy


def positive_null_vector(W: np.ndarray) -> np.ndarray | None:
    """lam >= 1 with W lam = 0 (an LP), or None when the wrenches are not in closure; the
    refinements start their closure multipliers from it."""
    from scipy.optimize import linprog  # only refinement seeds need the LP

    n = W.shape[1]
    res = linprog(
        np.ones(n), A_eq=W, b_eq=np.zeros(W.shape[0]), bounds=[(1, None)] * n, method="highs"
    )
    return np.minimum(res.x, 1e3) if res.success else None
