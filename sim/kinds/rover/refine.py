"""CasADi refinement of a GA path: the path itself is the variable.

The GA's path Q (its points, `planner.step` apart) moves sideways: point j goes to
Q_j + o(s_j) n_j, n_j the path's normal (from its tangent over about a metre) and o a
piecewise-linear offset in arc length with knots `refine.waypoint_spacing` apart, zero at the
start and the goal. The knot offsets are the variables; at zero the path is the GA's, point
for point, so the NLP's seed is the GA solution exactly and "never worse than its seed" means
never worse than the GA's path.

On that path the quasi-static model of `quasistatic` is written again in CasADi, with the
terrain (heights and gradient) as one B-spline interpolant and the non-smooth parts smoothed:
no wheel lifts off (all loaded), |T| is sqrt(T^2 + eps^2), the max over the wheels a
log-sum-exp, the skid's saturated slip a tanh, max(rho, 1/rho) exp(sqrt(ln^2 rho + eps^2)).
Constraints: every point clear of the nearby rocks by the rover's reach plus
`rover.clearance`, the chassis tilt within `rover.max_slope`, offsets within `TRUST` m.

`optim.refine.refine` asks IPOPT for a point no objective of which is worse than the seed's,
re-judges it with the exact objectives (`NLP.exact`) and steps back towards the seed if the
smooth model over-promised.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from sim.core.problem import NLP, Evaluation
from sim.kinds.rover.objectives import UNLOADED, resample
from sim.kinds.rover.quasistatic import G, RoverStatics, rocker_bogie_matrix, rocker_plane

if TYPE_CHECKING:
    from sim.kinds.rover.problem import RoverProblem

#: m, largest sideways move of a knot
TRUST = 2.5
#: largest interpolant grid side (a B-spline fit on 160 x 160 takes under a second)
MAX_INTERP = 160
#: m of path over which the normals' tangent is taken
NORMAL_SPAN = 1.0
EPS = 1e-4
#: smoothing of |T| (N), of |ln rho| and the sharpness of the max over the wheels: enough
#: to keep the Hessian tame (the exact objectives re-judge every result anyway)
T_SMOOTH = 0.5
RHO_SMOOTH = 0.01
LSE_BETA = 20.0


def terrain_interpolant(problem: RoverProblem, spacing: float | None) -> ca.Function:
    """(x, y) -> (h, dh/dx, dh/dy) as one B-spline over the terrain grid (coarsened)."""
    T = problem.terrain
    ny, nx = T.shape
    want = spacing if spacing is not None else T.resolution
    stride = max(1, round(want / T.resolution), math.ceil(max(nx, ny) / MAX_INTERP))
    jj = np.unique(np.append(np.arange(0, ny, stride), ny - 1))
    ii = np.unique(np.append(np.arange(0, nx, stride), nx - 1))
    sub = np.ix_(jj, ii)
    vals = np.stack([T.heights[sub], T.grad[sub][..., 0], T.grad[sub][..., 1]], axis=-1)
    xs, ys = ii * T.resolution, jj * T.resolution
    return ca.interpolant("terrain", "bspline", [xs.tolist(), ys.tolist()], vals.ravel().tolist())


def offset_basis(path: np.ndarray, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Hat functions (k, K) over the path's arc length with K interior knots about `spacing`
    apart (zero at both ends), and unit normals (k, 2) of the path."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n_int = max(1, round(s[-1] / spacing))
    knots = np.linspace(0.0, s[-1], n_int + 1)
    B = np.zeros((len(path), max(n_int - 1, 0)))
    for i in range(1, n_int):
        B[:, i - 1] = np.interp(s, knots[i - 1 : i + 2], [0.0, 1.0, 0.0])
    step = max(float(np.median(seg)) if len(seg) else 1.0, 1e-9)
    h = max(1, round(0.5 * NORMAL_SPAN / step))
    idx = np.arange(len(path))
    t = path[np.minimum(idx + h, len(path) - 1)] - path[np.maximum(idx - h, 0)]
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    return B, np.column_stack([-t[:, 1], t[:, 0]])


def path_nlp(problem: RoverProblem, x: np.ndarray) -> NLP:
    """The path NLP around the GA solution with weights x."""
    cfg = problem.config
    ro, _ = problem.judge(x[None])
    Q = ro.path(0)
    goal = np.asarray(cfg.goal, float)
    if np.linalg.norm(Q[-1] - goal) > 1e-9:  # never arrived: finish straight, then refine
        Q = resample(np.vstack([Q, goal]), cfg.planner.step)
    B, nrm = offset_basis(Q, cfg.refine.waypoint_spacing)
    k, K = B.shape
    if K == 0:
        raise ValueError("path too short to refine")
    st = problem.evaluator.statics
    rover = cfg.rover
    terrain = terrain_interpolant(problem, cfg.refine.grid)
    piece = cfg.planner.step

    # SX where the algebra is (path geometry; one segment's stance, mapped), MX for the graph
    # and the interpolant, so derivatives are generated for small functions only
    m = k - 1
    Ps = ca.SX.sym("P", 2, k)
    geometry = ca.Function(
        "geometry", [Ps], list(_geometry(Ps, st.wheel_xy, rover.turn_length, piece))
    )
    seg = _segment_function(st)

    w = ca.MX.sym("w", K)
    o = ca.mtimes(ca.sparsify(ca.DM(B)), w).T  # (1, k), each point on two knots
    P = ca.DM(Q.T) + ca.vertcat(o, o) * ca.DM(nrm.T)  # (2, k)
    wheel_mx, e_mx, kappa_mx, lxy_mx = geometry(P)
    surf = terrain.map(6 * m)(wheel_mx)  # (3, 6 m), six wheels per segment
    z = terrain.map(k)(P)[0, :]
    per_seg, tilt2_mx = seg.map(m)(ca.reshape(surf, 18, m), z[1:] - z[:-1], e_mx, kappa_mx, lxy_mx)
    f_mx = ca.sum2(per_seg)
    smooth = {name: f_mx[i] for i, name in enumerate(("f1", "f2", "f3", "f4"))}
    g = [tilt2_mx.T]
    lbg = [np.full(m, -np.inf)]
    ubg = [np.full(m, math.tan(rover.max_slope) ** 2)]
    rocks = _nearby_rocks(problem, Q, TRUST)
    need = problem.reach + rover.clearance
    for cx, cy, r in rocks:
        g.append(ca.sum1((P - ca.DM([cx, cy])) ** 2).T)
        lbg.append(np.full(k, (r + need) ** 2))
        ubg.append(np.full(k, np.inf))
    evaluator = problem.evaluator

    def paths_of(Wv: np.ndarray) -> np.ndarray:
        off = np.atleast_2d(np.asarray(Wv, float)) @ B.T  # (c, k)
        return Q[None] + off[..., None] * nrm[None]

    def exact(Wv: np.ndarray) -> Evaluation:
        paths = paths_of(Wv)
        metrics = evaluator.evaluate(paths, np.full(len(paths), k), piece)
        return Evaluation(
            F=metrics.F[:, problem.columns],
            G=problem.violations(np.zeros(len(paths)), metrics),
        )

    def decode(wv: np.ndarray) -> dict[str, Any]:
        path = paths_of(wv)[0]
        metrics = evaluator.evaluate(path[None], np.array([k]), piece)
        G_ = problem.violations(np.zeros(1), metrics)[0]
        out: dict[str, Any] = {
            "weights": {n: float(v) for n, v in zip(("w1", "w2", "w3", "w4"), x, strict=True)},
            "offsets": [float(v) for v in np.asarray(wv, float)],
        }
        return out | problem.describe_path(path, metrics, G_)

    w0 = np.zeros(K)
    seed = ca.Function("smooth", [w], [ca.vertcat(*smooth.values())])(w0)
    return NLP(
        w=w,
        w0=w0,
        lbw=np.full(K, -TRUST),
        ubw=np.full(K, TRUST),
        objectives=[smooth[name] for name in problem.names],
        g=ca.vertcat(*g),
        lbg=np.concatenate(lbg),
        ubg=np.concatenate(ubg),
        exact=exact,
        decode=decode,
        info={
            "knots": K,
            "points": k,
            "rocks": len(rocks),
            "smooth_seed": dict(zip(smooth, np.asarray(seed, float).ravel().tolist(), strict=True)),
        },
    )


def _nearby_rocks(problem: RoverProblem, path: np.ndarray, margin: float) -> np.ndarray:
    """Rocks that a path within `margin` of the seed could come near."""
    rocks = problem.terrain.rocks
    if not len(rocks):
        return rocks
    d = np.linalg.norm(path[:, None] - rocks[None, :, :2], axis=-1).min(axis=0) - rocks[:, 2]
    return rocks[d < margin + problem.reach + problem.config.rover.clearance + 0.5]


def _geometry(P, wheel_xy: np.ndarray, turn_length: float, piece: float):
    """Wheel contact points (2, 6 m, wheel-major), headings, curvature and plane lengths of
    the m segments of the path P (2, k): `objectives.PathEvaluator.segments` in CasADi."""
    k = P.shape[1]
    m = k - 1
    d = P[:, 1:] - P[:, :-1]
    lxy = ca.sqrt(ca.sum1(d**2) + EPS**2)
    e = d / ca.repmat(lxy, 2, 1)
    lat = ca.vertcat(-e[1, :], e[0, :])
    cross = e[0, :-1] * e[1, 1:] - e[1, :-1] * e[0, 1:]
    dot = ca.sum1(e[:, :-1] * e[:, 1:])
    # windowed sums as sparse products (a cumulative sum would make every segment depend on
    # all before it, and the Hessian dense)
    hw = max(1, round(turn_length / (2.0 * piece)))
    Mt = np.zeros((m - 1, m))
    Ma = np.zeros((m, m))
    for j in range(m):
        lo, hi = max(j - hw, 0), min(j + hw, m - 1)
        Mt[lo:hi, j] = 1.0
        Ma[lo:hi, j] += 1.0
        Ma[hi, j] += 0.5
        Ma[lo, j] -= 0.5
    turn = ca.mtimes(ca.atan2(cross, dot), ca.sparsify(ca.DM(Mt)))
    span = ca.mtimes(lxy, ca.sparsify(ca.DM(Ma)))
    kappa = turn / span
    mid = P[:, :-1] + 0.5 * d
    blocks = ca.vertcat(*[mid + float(a) * e + float(b) * lat for a, b in wheel_xy])  # (12, m)
    return ca.reshape(blocks, 2, 6 * m), e, kappa, lxy  # column 6 j + i: wheel i, segment j


def _rocker_plane_matrix(st: RoverStatics) -> np.ndarray:
    """The (3, 6) matrix of `quasistatic.rocker_plane` (linear in the hub heights)."""
    return rocker_plane(np.eye(6), st).T


def _segment_function(st) -> ca.Function:
    """One segment's smooth objective terms (4,) and squared chassis tilt from the terrain
    (h, dh/dx, dh/dy) at its six wheels (18,), its rise dz, heading e, curvature and plane
    length: `quasistatic.QuasiStatic.stance` and `objectives.PathEvaluator._objectives`
    written in CasADi, smoothed."""
    surf = ca.SX.sym("surf", 18)
    dz = ca.SX.sym("dz")
    e = ca.SX.sym("e", 2)
    kappa = ca.SX.sym("kappa")
    lxy = ca.SX.sym("lxy")
    S = ca.reshape(surf, 3, 6)
    h, gx, gy = S[0, :].T, S[1, :].T, S[2, :].T  # (6,)
    L = ca.sqrt(lxy**2 + dz**2)
    wx, wy = st.wheel_xy[:, 0], st.wheel_xy[:, 1]
    hub = h + st.radius * ca.sqrt(1 + gx**2 + gy**2)
    A = np.column_stack([np.ones(6), st.wheel_xy])
    if st.rocker is None:
        c = ca.mtimes(ca.DM(np.linalg.pinv(A)), hub)
    else:  # the linkage's plane (linear in the hubs, as `quasistatic.rocker_plane`)
        c = ca.mtimes(ca.DM(_rocker_plane_matrix(st)), hub)
    c1, c2 = c[1], c[2]
    q = ca.sqrt(1 + c1**2 + c2**2)
    Gn = st.mass * G / q
    Gx = st.mass * G * c1 / ca.sqrt(1 + c1**2)
    Gy = st.mass * G * c2 / q
    if st.rocker is None:
        a = ca.mtimes(ca.DM(np.linalg.inv(A.T @ A)), ca.vertcat(Gn, -Gx * st.cg, -Gy * st.cg))
        N = ca.mtimes(ca.DM(A), a) + st.k * (hub - ca.mtimes(ca.DM(A), c))
    else:  # the linkage's statics with equal tractions (linear in its right-hand side)
        inv = ca.DM(np.linalg.inv(rocker_bogie_matrix(st)))
        xb = st.rocker[1]
        W = st.unsprung * G / q
        Tb = Gx / 6.0
        b = [Gn, -Gx * st.cg, -Gy * st.cg]
        for m_, r_ in ((2, 4), (3, 5)):
            b.append(st.radius * 2 * Tb - W * ((wx[m_] - xb) + (wx[r_] - xb)))
        b.append(0.0 * Tb)
        N = ca.mtimes(inv, ca.vertcat(*b))
    share = 1.0 / 6.0  # every wheel on the ground
    # lateral slip; steered corner wheels roll where they go
    u = ca.DM.zeros(6) if st.corner else ca.DM(wx) * (kappa * st.speed)
    slip = ca.tanh(u / st.zone)
    moment = st.mu * ca.sum1(N * ca.DM(wx) * slip)
    dT = -moment / float(np.sum(wy**2)) * ca.DM(wy)  # sums to zero
    T = Gx * share + dT
    # one pass of the friction circle: the scrub is the regularised law on the slip
    # vector (u, s), s the tyre's slip for that traction
    F = st.mu * N
    s_long = T * st.zone / F
    lateral = F * u / ca.sqrt(st.zone**2 + u**2 + s_long**2)
    moment = ca.sum1(ca.DM(wx) * lateral)
    T = Gx * share - moment / float(np.sum(wy**2)) * ca.DM(wy)
    # each side's traction shared by its tyres' grip in series with the motors (as the
    # exact model's; its friction circle is left out here)
    k = st.mu * N / ca.sqrt(st.zone**2 + u**2)
    grip = k * st.motor / (k + st.motor)
    L_, R_ = [0, 2, 4], [1, 3, 5]
    sides = []
    for idx in ([0, 1, 2, 3, 4, 5], []) if st.corner else (L_, R_):  # one command if steered
        if not idx:
            sides.append(sides[0])
            continue
        tot = sum(T[i] for i in idx)
        g = sum(grip[i] for i in idx)
        sides.append({i: tot * grip[i] / g for i in idx})
    T = ca.vertcat(*[sides[i % 2][i] for i in range(6)])
    slope = gx * e[0] + gy * e[1]
    plan = 1 - ca.DM(wy) * kappa
    if st.corner:  # each wheel's distance from the turn's centre
        plan = ca.sqrt(plan**2 + (ca.DM(wx) * kappa) ** 2)
    omega = plan * ca.sqrt(1 + slope**2)
    w2 = omega**2 + EPS  # squared speeds, kept off zero
    left = (w2[2] + w2[4]) / w2[0]
    right = (w2[3] + w2[5]) / w2[1]
    log_rho = 0.5 * ca.log(left / right)
    # loads kept positive (a smooth max with a newton), the max over wheels a shifted
    # log-sum-exp (no overflow: the shift cancels in value and slope)
    floor = UNLOADED * st.mass * G
    N_pos = 0.5 * (N + ca.sqrt(N**2 + floor**2))
    ratio = ca.sqrt(T**2 + T_SMOOTH**2) / N_pos
    top = ca.mmax(ratio)
    smax = top + ca.log(ca.sum1(ca.exp(LSE_BETA * (ratio - top)))) / LSE_BETA
    f = ca.vertcat(
        L * ca.exp(ca.sqrt(log_rho**2 + RHO_SMOOTH**2)),
        L * smax,
        st.power_coeff * ca.sum1((T + st.crr * N) ** 2) * L / st.speed,
        L,
    )
    return ca.Function("segment", [surf, dz, e, kappa, lxy], [f, c1**2 + c2**2])
