"""The grasp synthesis problem: bit strings over boundary candidates, vectorised objectives,
and its smooth CasADi twin for refinement (contacts sliding along their edges)."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from sim.core import closure as gc
from sim.core import polygon as geometry
from sim.core.problem import NLP, Evaluation, Objective, Problem
from sim.kinds.grasp.config import GraspConfig

ANGLE_SUM = Objective("angle_sum", "min", "rad", "sum of force-line angles")
FORM_OBJECTIVES = (
    Objective("moment_sum", "max", "m", "sum of moments |M_cw|+|M_ccw|"),
    ANGLE_SUM,
)
FORCE_OBJECTIVES = (
    Objective("triangle_area", "max", "m^2", "contact triangle area"),
    Objective("force_focus", "min", "m", "force focus distance to CG"),
    ANGLE_SUM,
)
FORM_CONSTRAINTS = ("spacing", "area", "balance", "accessibility", "closure")
FORCE_CONSTRAINTS = ("spacing", "area", "friction_cones", "accessibility", "closure")


class GraspProblem(Problem):
    """Place k fingers on n boundary candidates (exactly k ones in a bit string)."""

    def __init__(self, config: GraspConfig):
        self.config = config
        self.form = config.closure == "form"
        self.vertices = config.vertices
        self.centroid = geometry.centroid(self.vertices)
        self.boundary = geometry.sample_boundary(
            self.vertices, config.boundary_points, config.fingertip
        )
        self.span_lo, self.span_hi = geometry.usable_span(self.vertices, config.fingertip)
        self.outline = geometry.as_polygon(self.vertices)
        self.k_ones = config.finger_count
        self.n_var = self.boundary.n
        self.mu = config.design_mu  # synthesis relies on part of the friction only
        self.objectives = FORM_OBJECTIVES if self.form else FORCE_OBJECTIVES
        self.constraints = FORM_CONSTRAINTS if self.form else FORCE_CONSTRAINTS
        self.scale = float(np.max(np.linalg.norm(self.vertices - self.centroid, axis=1)))
        self.min_area = 1e-3 * geometry.signed_area(self.vertices)
        self.moment_tol = 1e-6 * self.scale
        self.spacing = config.spacing
        self.margin = config.min_closure_margin
        self.edge_start, self.edge_dir, self.edge_len = geometry.edge_frames(self.vertices)
        k_pi = self.k_ones * np.pi
        self.hv_reference = (
            np.array([0.0, k_pi]) if self.form else np.array([0.0, 2 * self.scale, k_pi])
        )

    # -- exact, vectorised -------------------------------------------------------------
    def indices(self, X: np.ndarray) -> np.ndarray:
        """Candidate indices of the ones, in boundary order (pop, k)."""
        X = np.asarray(X, dtype=bool)
        return np.nonzero(X)[1].reshape(len(X), self.k_ones)

    def evaluate(self, X: np.ndarray) -> Evaluation:
        idx = self.indices(X)
        return self.evaluate_contacts(self.boundary.points[idx], self.boundary.normals[idx])

    def evaluate_contacts(self, P: np.ndarray, N: np.ndarray) -> Evaluation:
        """Objectives and constraints of grasps given directly as contact arrays (pop, k, 2)."""
        c = self.centroid
        angles = gc.force_line_angles(P, N, c).sum(axis=1)
        area = gc.contact_polygon_area(P)
        spacing = self.spacing - gc.min_pairwise_distance(P)
        g_area = self.min_area - area
        if self.form:
            access = gc.largest_normal_gap(N) - (np.pi - 1e-6)
            m = gc.moments(P, N, c)
            closure = gc.closure_margin(gc.wrenches(P, N, c, self.scale)) + self.margin
            F = np.column_stack([np.abs(m).sum(axis=1), angles])
            G = np.column_stack([spacing, g_area, gc.balance(m, self.moment_tol), access, closure])
        else:
            # with friction a finger blocks every translation its cone can push against
            E = gc.friction_edges(N, self.mu)
            access = gc.largest_normal_gap(E) - (np.pi - 1e-6)
            W = gc.wrenches(np.repeat(P, 2, axis=1), E, c, self.scale)
            closure = gc.closure_margin(W) + self.margin
            cone_area, focus_xy = gc.cone_intersection(P, N, self.mu, self.outline, 4 * self.scale)
            focus = np.where(cone_area > 0, np.linalg.norm(focus_xy - c, axis=1), 2 * self.scale)
            cones = 1e-6 * self.min_area - cone_area
            F = np.column_stack([area, focus, angles])
            G = np.column_stack([spacing, g_area, cones, access, closure])
        return Evaluation(F=F, G=G)

    def focus_point(self, P: np.ndarray, N: np.ndarray) -> np.ndarray | None:
        """Where the friction cones of contacts P, N (k, 2) meet (the centroid of their
        intersection, as `force_focus` measures it), or None if they do not meet."""
        area, xy = gc.cone_intersection(P[None], N[None], self.mu, self.outline, 4 * self.scale)
        return xy[0] if area[0] > 0 else None

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        idx = self.indices(np.asarray(x)[None])[0]
        out = self.contacts_json(self.boundary.points[idx], self.boundary.normals[idx])
        out["candidates"] = [int(i) for i in idx]
        return out

    def contacts_json(self, P: np.ndarray, N: np.ndarray) -> dict[str, Any]:
        """DESIGN.md's contact description: object frame, metres, inward unit normals."""
        contacts = [
            {"point": [float(p[0]), float(p[1])], "normal": [float(n[0]), float(n[1])]}
            for p, n in zip(P, N, strict=True)
        ]
        out: dict[str, Any] = {"contacts": contacts}
        if not self.form:
            out["mu"] = self.config.mu
        return out

    # -- smooth twin for CasADi ----------------------------------------------------------
    def refinement(self, x: np.ndarray) -> NLP:
        import casadi as ca  # only when refining (keeps `cosim validate` light)

        from sim.core.nlp import NLPBuilder

        idx = self.indices(np.asarray(x)[None])[0]
        edges = self.boundary.edge[idx]
        a, u, L = self.edge_start[edges], self.edge_dir[edges], self.edge_len[edges]
        N = self.boundary.normals[idx]
        k = self.k_ones
        h = geometry.perimeter(self.vertices) / self.boundary.n
        clearance = np.minimum(0.25 * h, 0.25 * L)
        lbs = np.maximum(clearance, self.span_lo[edges])
        ubs = np.minimum(L - clearance, self.span_hi[edges])
        s0 = np.clip(self.boundary.s[idx], lbs, ubs)

        nlp = NLPBuilder()
        s = nlp.variables(ca.SX.sym("s", k), s0, lbs, ubs)
        P = [a[i] + s[i] * u[i] for i in range(k)]
        c = self.centroid
        r = [P[i] - c for i in range(k)]
        m = [r[i][0] * N[i][1] - r[i][1] * N[i][0] for i in range(k)]
        eps = 1e-9 * self.scale
        angle = sum(
            ca.atan2(ca.sqrt(m[i] ** 2 + eps**2), -(N[i][0] * r[i][0] + N[i][1] * r[i][1]))
            for i in range(k)
        )
        P0 = a + s0[:, None] * u
        m0 = gc.moments(P0[None], N[None], c)[0]
        msign = np.where(np.abs(m0) > self.moment_tol, np.sign(m0), 0.0)
        area_expr = 0.5 * sum(
            P[i][0] * P[(i + 1) % k][1] - P[(i + 1) % k][0] * P[i][1] for i in range(k)
        )
        area_sign = 1.0 if geometry.signed_area(P0) >= 0 else -1.0

        for i, j in itertools.combinations(range(k), 2):
            d = P[i] - P[j]
            nlp.constrain(d[0] ** 2 + d[1] ** 2, self.spacing**2, np.inf)
        nlp.constrain(area_sign * area_expr, self.min_area, np.inf)

        # closure: the wrenches of the normals (form) or of the cone edges (force)
        if self.form:
            dirs = [N[i] for i in range(k)]
            pts = P
        else:
            E = gc.friction_edges(N[None], self.mu)[0]
            dirs = [E[j] for j in range(2 * k)]
            pts = [P[j // 2] for j in range(2 * k)]
        W = ca.horzcat(
            *[
                ca.vertcat(d[0], d[1], ((p[0] - c[0]) * d[1] - (p[1] - c[1]) * d[0]) / self.scale)
                for d, p in zip(dirs, pts, strict=True)
            ]
        )
        nlp.closure(W, s, s0)

        if self.form:
            for i in range(k):
                if msign[i] != 0:
                    nlp.constrain(msign[i] * m[i], self.moment_tol, np.inf)
            moment_sum = sum(
                msign[i] * m[i] if msign[i] != 0 else ca.sqrt(m[i] ** 2 + eps**2) for i in range(k)
            )
            objectives = [moment_sum, angle]
        else:
            # force lines meet, in the least-squares sense, at q: a smooth stand-in for the
            # centroid of the cone intersection (the exact focus re-judges the result)
            A = sum(np.eye(2) - np.outer(N[i], N[i]) for i in range(k))
            Ainv = np.linalg.inv(A)
            rhs = sum(ca.mtimes(np.eye(2) - np.outer(N[i], N[i]), P[i]) for i in range(k))
            q = ca.mtimes(Ainv, rhs)
            focus = ca.sqrt((q[0] - c[0]) ** 2 + (q[1] - c[1]) ** 2 + eps**2)
            objectives = [area_sign * area_expr, focus, angle]

        n_s = k

        def exact(Wv: np.ndarray) -> Evaluation:
            S = np.asarray(Wv)[:, :n_s]
            Pv = a[None] + S[..., None] * u[None]
            return self.evaluate_contacts(Pv, np.broadcast_to(N, Pv.shape).copy())

        def decode(wv: np.ndarray) -> dict[str, Any]:
            S = np.asarray(wv)[:n_s]
            out = self.contacts_json(a + S[:, None] * u, N)
            out["edges"] = [int(e) for e in edges]
            out["arc"] = [float(v) for v in S]
            return out

        return nlp.build(objectives, exact, decode)
