"""The smooth CasADi twin of the biped step for IPOPT: the same gait code
(`sim.kinds.biped.gait.sample`) called with CasADi symbols, |.| smoothed as sqrt(x^2 + eps^2),
and the ZMP, reach, joint-limit, ground-force and clearance constraints sampled
`gait.dense_factor` times as densely as the GA does. The NLP's `exact` is the GA's own
evaluation, so `optim.refine.refine` keeps a refined gait never worse than its seed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from sim.core.problem import NLP
from sim.kinds.biped import gait
from sim.kinds.biped import spatial as sp

if TYPE_CHECKING:
    from sim.kinds.biped.problem import BipedProblem

#: W, smoothing of |tau theta_dot| (a power)
POWER_EPS = 0.1
#: |.| smoothed and 9 variables: a limited-memory Hessian is far cheaper than the exact one
#: (thousands of sampled constraints) and needs no more iterations
IPOPT_OPTIONS = {
    "hessian_approximation": "limited-memory",
    "mu_strategy": "monotone",
    "mu_init": 1e-3,  # the seed is near feasible: a small barrier lets it move at once
    "limited_memory_max_history": 12,
    "tol": 1e-6,
    "acceptable_tol": 1e-3,
    "acceptable_iter": 5,
}
#: IPOPT iterations of the dense stage (after the GA's samples), see BipedProblem.refinement
DENSE_POLISH_ITER = 10
#: smooth constraint rows (g >= 0) kept in the NLP: those below this at the seed
KEEP_BELOW = {
    "zmp": np.inf,
    "reach": 0.05,
    "joint_limits": 0.3,
    "normal_force": 0.5,
    "friction": 0.3,
    "clearance": 0.03,
}
#: joints whose angle does not depend on P (the waist holds the configured lean)
FIXED_JOINTS = (12, 13)


class SmoothStep:
    """One CasADi Function per spline segment: (P, u) -> (smooth |power| sum, constraints
    g >= 0)."""

    def __init__(self, problem: BipedProblem):
        self.problem = problem
        s, cfg = problem.setup, problem.config
        P = ca.SX.sym("P", len(gait.PARAM_NAMES))
        u = ca.SX.sym("u")
        Pl = [P[k] for k in range(P.shape[0])]
        lim = s.model.limits
        self.functions = []
        self.rows: list[list[str]] = []
        for seg in range(4):
            out = gait.sample(sp.CA, s, Pl, seg, u)
            power = [tau * qd for tau, qd in zip(out["tau"], out["qd"], strict=True)]
            integrand = sum(ca.sqrt(p * p + POWER_EPS**2) for p in power)
            support = s.supports[gait.PHASES[seg]]
            x, y = out["zmp"]
            g, names = [], []
            for e in range(len(support.b)):
                a0, a1 = float(support.A[e, 0]), float(support.A[e, 1])
                g.append(float(support.b[e]) - (a0 * x + a1 * y) - cfg.gait.zmp_margin)
                names.append("zmp")
            for d in out["reach"]:
                g.append(s.model.reach - d)
                names.append("reach")
            for j, qj in enumerate(out["q"]):
                if j in FIXED_JOINTS:
                    continue
                g += [qj - lim[j, 0], lim[j, 1] - qj]
                names += ["joint_limits", "joint_limits"]
            w = s.weight
            g.append((out["fn"] - cfg.gait.min_normal_force * w) / w)
            names.append("normal_force")
            g.append(((s.mu * out["fn"]) ** 2 - out["ft"] ** 2) / (w * w))
            names.append("friction")
            for gap in out.get("gaps", []):
                g.append(gap)
                names.append("clearance")
            self.functions.append(
                ca.Function(f"biped_seg{seg}", [P, u], [integrand, ca.vertcat(*g)])
            )
            self.rows.append(names)


def build_nlp(problem: BipedProblem, x0: np.ndarray, dense: int | None = None) -> NLP:
    """The refinement NLP around GA solution x0 (P within the GA's bounds); constraints
    sampled `dense` (odd; default `gait.dense_factor`) times as densely as the GA does."""
    smooth = problem.smooth
    s, cfg = problem.setup, problem.config
    # IPOPT works on the unit box: P = xl + (xu - xl) w (the parameters' ranges differ 10x)
    lo, span = np.asarray(problem.xl, float), np.asarray(problem.xu - problem.xl, float)
    w = ca.MX.sym("w", problem.n_var)
    P = lo + span * w
    x0 = np.clip(np.asarray(x0, float), problem.xl, problem.xu)
    w0 = (x0 - lo) / span
    work = 0
    g = []
    names: list[str] = []
    dense = cfg.gait.dense_factor if dense is None else dense
    for seg, f in enumerate(smooth.functions):
        # the GA's samples (midpoints of n parts) are every dense-th of the midpoints of
        # n * dense parts (dense odd): one map gives W on the first and g on all
        n = s.samples[seg]
        vals, gs = f.map(n * dense)(P, gait.segment_points(n * dense)[None, :])
        ta, tb = gait.segment_span(s, P[0], seg)
        work = work + (tb - ta) / n * ca.sum2(vals[:, dense // 2 :: dense])
        g.append(ca.vec(gs))
        names += smooth.rows[seg] * (n * dense)
    gv = ca.vertcat(*g)
    # rows far from active at the seed are left out (IPOPT's own cost grows with the rows);
    # the exact re-judging and the line search of `optim.refine` still guard all of them
    g0 = np.asarray(ca.Function("g0", [w], [gv])(w0), float).ravel()
    keep = [k for k, (name, v) in enumerate(zip(names, g0, strict=True)) if v < KEEP_BELOW[name]]
    gv = gv[keep]
    ng = gv.shape[0]

    def exact(W: np.ndarray):
        return problem.evaluate(lo + span * np.asarray(W, float))

    def decode(wv: np.ndarray):
        return problem.decode(lo + span * np.asarray(wv, float))

    return NLP(
        w=w,
        w0=w0,
        lbw=np.zeros(problem.n_var),
        ubw=np.ones(problem.n_var),
        objectives=[work],
        g=gv,
        lbg=np.zeros(ng),
        ubg=np.full(ng, np.inf),
        exact=exact,
        decode=decode,
        info={
            "constraints": ng,
            "constraints_sampled": len(names),
            "samples_dense": int(sum(s.samples) * dense),
            "ipopt": IPOPT_OPTIONS,
        },
    )


def smooth_work(problem: BipedProblem, x: np.ndarray) -> float:
    """The NLP's objective at P = x (the smooth W bounds the exact W from above)."""
    nlp = build_nlp(problem, x)
    return float(ca.Function("W", [nlp.w], [nlp.objectives[0]])(nlp.w0))


def parameters(problem: BipedProblem, w: np.ndarray) -> np.ndarray:
    """P of a refined point (the NLP works on the unit box)."""
    return problem.xl + (problem.xu - problem.xl) * np.asarray(w, float)
