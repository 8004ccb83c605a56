"""Where N robots should hold the object: the lecture's single-objective GA.

A bit string over boundary candidates marks the places (its count of ones is N, chosen by the
GA within [robots.min, robots.max]). With unit normal forces at the places,

    f = ((|M_cw| + |M_ccw|) / N^k) * 1 / (|N_cw - N_ccw| + eps)

is maximised subject to form closure and robots that fit side by side. Because N^k (k > 1)
grows faster than the moment sum and the balance term rewards N_cw = N_ccw, the smallest
balanced closure, N = 4, wins (lecture 20).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from sim.core import closure as gc
from sim.core import polygon as geometry
from sim.core.polygon import Outline
from sim.core.problem import NLP, Evaluation, Objective, Problem
from sim.kinds.swarm.config import PlacementConfig, SwarmBase

OBJECTIVES = (Objective("capture_quality", "max", "m"),)
CONSTRAINTS = ("spacing", "closure")


class SwarmPlacementProblem(Problem):
    """Choose N and the robots' places on the object boundary."""

    objectives = OBJECTIVES
    constraints = CONSTRAINTS

    def __init__(self, config: SwarmBase):
        self.config = config
        self.vertices = config.object.vertices
        self.centroid = np.zeros(2)
        self.boundary = candidates(self.vertices, config.placement, config.robots.radius)
        self.n_var = self.boundary.n
        self.ones_range = (config.robots.min, config.robots.max)
        self.k = config.placement.k
        self.eps = config.placement.eps
        self.radius = config.robots.radius
        self.scale = config.circumradius
        self.moment_tol = 1e-6 * self.scale
        self.min_gap = 2 * self.radius + config.placement.clearance
        self.margin = config.placement.min_closure_margin
        self.hv_reference = None

    def evaluate(self, X: np.ndarray) -> Evaluation:
        """Vectorised per swarm size: rows with the same N are evaluated together."""
        X = np.asarray(X, dtype=bool)
        counts = X.sum(axis=1)
        F = np.zeros((len(X), 1))
        G = np.zeros((len(X), len(CONSTRAINTS)))
        for n in np.unique(counts):
            rows = np.flatnonzero(counts == n)
            if n < 2:
                F[rows, 0] = 0.0
                G[rows] = 1.0
                continue
            idx = np.nonzero(X[rows])[1].reshape(len(rows), n)
            P, N = self.boundary.points[idx], self.boundary.normals[idx]
            F[rows, 0] = self.quality(P, N)
            G[rows] = self.violations(P, N)
        return Evaluation(F=F, G=G)

    def evaluate_places(self, P: np.ndarray, N: np.ndarray) -> Evaluation:
        """Objective and constraints of equal-size placements given as arrays (pop, n, 2)."""
        return Evaluation(F=self.quality(P, N)[:, None], G=self.violations(P, N))

    def quality(self, P: np.ndarray, N: np.ndarray) -> np.ndarray:
        """The lecture's f for grasps of equal size (pop, n, 2) -> (pop,)."""
        m = gc.moments(P, N, self.centroid)
        tol = self.moment_tol
        m_ccw = np.where(m > tol, m, 0.0).sum(axis=1)
        m_cw = np.where(m < -tol, -m, 0.0).sum(axis=1)
        n = P.shape[1]
        return (m_cw + m_ccw) / n**self.k / (gc.balance(m, tol) + self.eps)

    def violations(self, P: np.ndarray, N: np.ndarray) -> np.ndarray:
        """Robot discs (centres off the boundary by their radius) overlap; not form closure."""
        centres = P - N * self.radius
        spacing = self.min_gap - gc.min_pairwise_distance(centres)
        W = gc.wrenches(P, N, self.centroid, self.scale)
        closure = gc.closure_margin(W) + self.margin
        return np.column_stack([spacing, closure])

    def indices(self, x: np.ndarray) -> np.ndarray:
        return np.flatnonzero(np.asarray(x, dtype=bool))

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        idx = self.indices(x)
        P, N = self.boundary.points[idx], self.boundary.normals[idx]
        return places_json(P, N, self.radius, self.config.placement.margin) | {
            "candidates": [int(i) for i in idx]
        }

    # -- smooth twin for CasADi -----------------------------------------------------------
    def refinement(self, x: np.ndarray) -> NLP | None:
        """Slide each place along its edge (arc position s_i, clear of the corners), keeping
        N, which robots turn the object which way (so the balance term is fixed and f is
        smooth), the spacing of the robot discs and form closure (W lam = 0, lam >= 1)."""
        import casadi as ca  # only when refining (keeps `cosim validate` light)

        from sim.core.nlp import NLPBuilder

        idx = self.indices(x)
        n = len(idx)
        if n < 2:
            return None
        start, direction, length = geometry.edge_frames(self.vertices)
        edges = self.boundary.edge[idx]
        a, u, L = start[edges], direction[edges], length[edges]
        Nrm = self.boundary.normals[idx]
        cc = self.config.placement.corner_clearance
        lbs = np.minimum(np.full(n, cc), 0.5 * L)
        ubs = np.maximum(L - cc, 0.5 * L)
        s0 = np.clip(self.boundary.s[idx], lbs, ubs)
        P0 = a + s0[:, None] * u
        m0 = gc.moments(P0[None], Nrm[None], self.centroid)[0]
        sign = np.where(np.abs(m0) > self.moment_tol, np.sign(m0), 0.0)
        bal = float(gc.balance(m0[None], self.moment_tol)[0])

        nlp = NLPBuilder()
        s = nlp.variables(ca.SX.sym("s", n), s0, lbs, ubs)
        P = [a[i] + s[i] * u[i] for i in range(n)]
        m = [P[i][0] * Nrm[i][1] - P[i][1] * Nrm[i][0] for i in range(n)]
        f = sum(sign[i] * m[i] for i in range(n)) / n**self.k / (bal + self.eps)
        for i in range(n):
            if sign[i] != 0:
                nlp.constrain(sign[i] * m[i], 2 * self.moment_tol, np.inf)
        C = [P[i] - Nrm[i] * self.radius for i in range(n)]
        for i, j in itertools.combinations(range(n), 2):
            d = C[i] - C[j]
            nlp.constrain(d[0] ** 2 + d[1] ** 2, self.min_gap**2, np.inf)
        W = ca.horzcat(*[ca.vertcat(Nrm[i][0], Nrm[i][1], m[i] / self.scale) for i in range(n)])
        nlp.closure(W, s, s0)

        def exact(Wv: np.ndarray) -> Evaluation:
            S = np.asarray(Wv)[:, :n]
            Pv = a[None] + S[..., None] * u[None]
            return self.evaluate_places(Pv, np.broadcast_to(Nrm, Pv.shape).copy())

        def decode(wv: np.ndarray) -> dict[str, Any]:
            S = np.asarray(wv)[:n]
            out = places_json(a + S[:, None] * u, Nrm, self.radius, self.config.placement.margin)
            out["edges"] = [int(e) for e in edges]
            out["arc"] = [float(v) for v in S]
            return out

        return nlp.build([f], exact, decode)


def candidates(
    vertices: np.ndarray, placement: PlacementConfig, radius: float
) -> geometry.Boundary:
    """Boundary samples a robot can actually take: not near a vertex (a disc there would slip
    off the corner and its normal force would be ill defined), and with room for the disc all
    the way from its standby place on the expanded boundary in to the contact (no place deep
    in a notch of a concave outline)."""
    b = geometry.sample_boundary(vertices, placement.boundary_points)
    d = np.linalg.norm(b.points[:, None, :] - vertices[None], axis=-1).min(axis=1)
    keep = d >= placement.corner_clearance
    outline = Outline(vertices)
    for lam in np.linspace(0.0, 1.0, 6):
        centres = b.points - b.normals * (radius + lam * placement.margin)
        keep &= outline.signed_distance(centres) >= radius * (1 - 1e-6)
    return geometry.Boundary(b.points[keep], b.normals[keep], b.edge[keep], b.s[keep])


def most_that_fit(vertices: np.ndarray, placement: PlacementConfig, radius: float) -> int:
    """How many robot discs the usable places take at most without overlapping (greedy from
    every start along the boundary: exact for convex outlines up to the sampling)."""
    b = candidates(vertices, placement, radius)
    centres = b.points - b.normals * radius
    gap = 2 * radius + placement.clearance
    ok = np.linalg.norm(centres[:, None] - centres[None], axis=-1) >= gap * (1 - 1e-9)
    n = len(centres)
    best = 0
    for start in range(n):
        chosen = [start]
        for j in range(start + 1, start + n):
            j %= n
            if all(ok[j, c] for c in chosen):
                chosen.append(j)
        best = max(best, len(chosen))
    return best


def places_json(P: np.ndarray, N: np.ndarray, radius: float, margin: float) -> dict[str, Any]:
    """The decoded placement: object frame, metres, inward unit normals; where each robot's
    centre touches (`centre`) and waits on the expanded boundary (`standby`)."""
    places = []
    for p, n in zip(P, N, strict=True):
        c = p - n * radius
        s = p - n * (radius + margin)
        places.append(
            {
                "point": [float(p[0]), float(p[1])],
                "normal": [float(n[0]), float(n[1])],
                "centre": [float(c[0]), float(c[1])],
                "standby": [float(s[0]), float(s[1])],
            }
        )
    return {"robots": {"count": len(places), "places": places}}
