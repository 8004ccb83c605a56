"""The lecture's gait parametrisation: 9 parameters P -> knots -> hip and swing-foot cubic
splines -> leg IK -> joint angles -> inverse dynamics -> torques, ZMP, work.

One step runs from t0 = 0 to tc = T in the frame of the stance foot (the left foot; its sole
point under the ankle is the origin, x along the walking direction). Knots
[t0, td1, tm, td2, tc] = [0, r T/2, T/2, T - r T/2, T]: DSP1 (the rear, right foot still
down, weight passing onto the left), SSP (the right foot swings from -L to +L), DSP2 (both
down again). The next step is this one mirrored (y -> -y) with the roles swapped, so
theta_right(t) = theta_left(t - t_c) (the right leg's roll and yaw axes are mirrored in the
model, see `sim.kinds.biped.model`).

P (bounds in `bounds`):
    P1 dsp     double-support share of the step, r
    P2 hip_x0  hip x at t0 relative to the stance ankle, m (hip x at tc: P2 + L)
    P3 hip_v   hip forward speed at t0 and tc, in units of L / T
    P4 hip_z0  hip height at t0 and tc above the ground line, m
    P5 hip_zm  hip height at tm, m
    P6 hip_y0  hip sideways offset from the midline at t0, m (towards the stance foot > 0);
               at tc it is -P6 (mirror symmetry)
    P7 hip_ym  hip sideways offset at tm, m
    P8 hip_vy  hip sideways speed at t0, m/s (at tc: -P8)
    P9 foot_h  swing-foot lift at tm, m (above the higher tread on stairs)

Hip x is a cubic through (t0, tc) with the end speeds; hip y and z are clamped cubic splines
through (t0, tm, tc); the swing foot's sole point rises along a clamped cubic spline through
(td1, tm, td2) and moves from -L to +L along a cubic with zero end speeds (on stairs a quintic,
zero speed and acceleration at both ends, so that the sole rises before it moves over the
stair edge; the cubic needs less work elsewhere). With a
turning angle psi the swing foot turns from -psi to +psi about the vertical and the pelvis
from -psi/2 to +psi/2 (constant rate), positions rotating with half the foot's yaw: a steady
turn of psi per step. The joint velocities and accelerations are central differences of the
IK over `FD_STEP` seconds (the IK is closed form and smooth, so they are accurate to ~1e-8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.config import BipedConfig, StairsTerrain
from sim.kinds.biped.model import LEFT_FOOT_LINK, RIGHT_FOOT_LINK, BipedModel, build_model
from sim.kinds.biped.spatial import Mat, Ops, Vec
from sim.kinds.biped.zmp import Support, zmp

PARAM_NAMES = (
    "dsp",
    "hip_x0",
    "hip_v",
    "hip_z0",
    "hip_zm",
    "hip_y0",
    "hip_ym",
    "hip_vy",
    "foot_h",
)
PARAM_UNITS = ("1", "m", "L/T", "m", "m", "m", "m", "m/s", "m")
FD_STEP = 1e-4  # s
#: m, on stairs a sole corner keeps clear of the tread this far ahead (toes) or behind (heels)
EDGE_MARGIN = 0.02
#: phase of each of the four spline segments [t0,td1], [td1,tm], [tm,td2], [td2,tc]
PHASES = ("dsp1", "ssp", "ssp", "dsp2")


@dataclass(frozen=True)
class Pose:
    sole: np.ndarray  # the sole point under the ankle, (3,)
    rotation: np.ndarray  # (3, 3)


@dataclass(frozen=True)
class StepSetup:
    """Everything about one step that does not depend on P (numbers from the scenario)."""

    model: BipedModel
    L: float
    T: float
    d: float  # half the lateral distance between the ankles
    rise: float
    slope: float
    turn: float
    lean: float
    stairs: bool
    rear_L: float  # the rear foot's distance behind at lift-off (steady walking: L)
    rear_turn: float  # its turn (steady walking: turn): lift-off yaw -rear_turn
    tread_offset: float  # stairs: tread centres sit this far ahead of the ankles (mid-foot)
    peak_base: float
    mu: float
    weight: float
    stance: Pose
    lift_off: Pose
    landing: Pose
    supports: dict[str, Support]
    samples: tuple[int, int, int, int]


def _rz_ry(yaw: float, slope: float) -> np.ndarray:
    cz, sz = math.cos(yaw), math.sin(yaw)
    cy, sy = math.cos(-slope), math.sin(-slope)
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
    ry = np.array([[cy, 0, sy], [0, 1.0, 0], [-sy, 0, cy]])
    return rz @ ry


def segment_samples(n: int) -> tuple[int, int, int, int]:
    """Samples per segment for n per step: about 15 % in each double support."""
    nd = max(2, round(0.15 * n))
    ns = max(2, (n - 2 * nd) // 2)
    return (nd, ns, ns, nd)


def tread_offset(config: BipedConfig) -> float:
    """On stairs the foot's middle, not its ankle, is at the middle of the tread."""
    f = config.robot.foot
    return 0.5 * (f.l_af - f.l_ab) if isinstance(config.terrain, StairsTerrain) else 0.0


def make_setup(config: BipedConfig, samples: int | None = None) -> StepSetup:
    model = build_model(config)
    g = config.gait
    L, d, rise, slope, psi = g.step_length, 0.5 * config.spacing, config.rise, config.slope, g.turn
    stance = Pose(np.zeros(3), _rz_ry(0.0, slope))

    def placed(x: float, sign: float, psi: float) -> Pose:
        c, s = math.cos(sign * psi / 2), math.sin(sign * psi / 2)
        sole = np.array([c * x + s * 2 * d, s * x - c * 2 * d, sign * rise])
        return Pose(sole, _rz_ry(sign * psi, slope))

    # the rear foot where the last step put it (steady walking: this step mirrored)
    rear_length = g.rear_length if g.rear_length is not None else L
    rear_turn = g.rear_turn if g.rear_turn is not None else psi
    lift_off, landing = placed(-rear_length, -1.0, rear_turn), placed(L, 1.0, psi)
    corners = model.sole_corners()

    def sole_points(pose: Pose) -> np.ndarray:
        ankle = pose.sole + pose.rotation @ np.array([0, 0, model.ankle_height])
        return ankle + corners @ pose.rotation.T

    def double(other: Pose) -> Support:
        pts = np.vstack([sole_points(stance), sole_points(other)])
        origin = 0.5 * (stance.sole + other.sole)
        rotation = np.eye(3) if isinstance(config.terrain, StairsTerrain) else stance.rotation
        return Support.from_points(origin, rotation, pts)

    supports = {
        "dsp1": double(lift_off),
        "ssp": Support.from_points(stance.sole, stance.rotation, sole_points(stance)),
        "dsp2": double(landing),
    }
    return StepSetup(
        model=model,
        L=L,
        T=g.step_time,
        d=d,
        rise=rise,
        slope=slope,
        turn=psi,
        lean=g.torso_lean,
        stairs=isinstance(config.terrain, StairsTerrain),
        rear_L=rear_length,
        rear_turn=rear_turn,
        tread_offset=tread_offset(config),
        peak_base=max(0.0, rise) if isinstance(config.terrain, StairsTerrain) else 0.0,
        mu=config.terrain.mu,
        weight=model.mass * 9.81,
        stance=stance,
        lift_off=lift_off,
        landing=landing,
        supports=supports,
        samples=segment_samples(samples or g.samples),
    )


def bounds(setup: StepSetup, config: BipedConfig) -> tuple[np.ndarray, np.ndarray]:
    """Box bounds of P."""
    m = setup.model
    leg = m.thigh + m.shank
    z_lo, z_hi = m.ankle_height + 0.55 * leg, m.ankle_height + m.reach
    L, d, T = setup.L, setup.d, setup.T
    lift_lo = config.gait.clearance
    xl = np.array([0.1, -L, 0.2, z_lo, z_lo, -1.5 * d, -0.5 * d, -4 * d / T, lift_lo])
    xu = np.array([0.6, 0.0, 2.0, z_hi, z_hi, 1.5 * d, 1.5 * d, 4 * d / T, lift_lo + 0.25 * leg])
    return xl, xu


def knots(setup: StepSetup, r: Any) -> tuple[Any, Any, Any, Any, Any]:
    T = setup.T
    return (0.0, 0.5 * r * T, 0.5 * T, T - 0.5 * r * T, T)


def segment_span(setup: StepSetup, r: Any, seg: int) -> tuple[Any, Any]:
    k = knots(setup, r)
    return k[seg], k[seg + 1]


def hermite(y0: Any, m0: Any, y1: Any, m1: Any, h: Any, s: Any) -> tuple[Any, Any, Any]:
    """Cubic through (0, y0) and (h, y1) with end slopes m0, m1 (per second), at s = t/h:
    value, first and second time derivatives."""
    s2 = s * s
    s3 = s2 * s
    h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
    v = h00 * y0 + h10 * h * m0 + h01 * y1 + h11 * h * m1
    dv = (d00 * y0 + d10 * h * m0 + d01 * y1 + d11 * h * m1) / h
    ddv = (e00 * y0 + e10 * h * m0 + e01 * y1 + e11 * h * m1) / (h * h)
    return v, dv, ddv


def _three_knot(y0, m0, y1, y2, m2, h, t, first: bool):
    """Clamped cubic spline through (0, y0), (h, y1), (2h, y2) with end slopes m0, m2."""
    m1 = (3.0 * (y2 - y0) / h - m0 - m2) / 4.0
    if first:
        return hermite(y0, m0, y1, m1, h, t / h)
    return hermite(y1, m1, y2, m2, h, (t - h) / h)


@dataclass
class Pelvis:
    p: Vec
    R: Mat
    v: Vec
    w: Vec
    a: Vec
    alpha: Vec
    yaw: Any


def pelvis(ops: Ops, s: StepSetup, P: list[Any], seg: int, t: Any) -> Pelvis:
    """Pelvis pose and motion at time t (t within segment `seg`, or a hair outside)."""
    T, L, psi = s.T, s.L, s.turn
    v0 = P[2] * L / T
    x, xd, xdd = hermite(P[1], v0, P[1] + L, v0, T, t / T)
    first = seg < 2
    y, yd, ydd = _three_knot(P[5], P[7], P[6], -P[5], -P[7], 0.5 * T, t, first)
    z, zd, zdd = _three_knot(P[3], 0.0, P[4], P[3], 0.0, 0.5 * T, t, first)
    y = y - s.d
    k = s.rise / L
    z, zd, zdd = z + k * x, zd + k * xd, zdd + k * xdd
    # from half the last step's turn behind to half this one's ahead (steady: -psi/2..psi/2)
    wz = 0.5 * (psi + s.rear_turn) / T
    yaw = -0.5 * s.rear_turn + wz * t
    c, sn = ops.cos(yaw), ops.sin(yaw)

    def rot2(a, b):
        return c * a - sn * b, sn * a + c * b

    px, py = rot2(x, y)
    vx, vy = rot2(xd - wz * y, yd + wz * x)
    ax, ay = rot2(xdd - 2 * wz * yd - wz * wz * x, ydd + 2 * wz * xd - wz * wz * y)
    return Pelvis(
        p=(px, py, z),
        R=sp.rot(2, c, sn),
        v=(vx, vy, zd),
        w=(0.0, 0.0, wz),
        a=(ax, ay, zdd),
        alpha=sp.ZERO,
        yaw=yaw,
    )


def swing_foot(ops: Ops, s: StepSetup, P: list[Any], seg: int, t: Any) -> tuple[Vec, Mat]:
    """The swing foot's sole point and rotation at time t."""
    if seg in (0, 3):
        pose = s.lift_off if seg == 0 else s.landing
        rot: Mat = tuple(sp.const_vec(r) for r in pose.rotation)  # type: ignore[assignment]
        return sp.const_vec(pose.sole), rot
    _, td1, _, td2, _ = knots(s, P[0])
    span = td2 - td1
    sig = (t - td1) / span
    if s.stairs:
        # quintic: zero speed and acceleration at lift-off and touch-down, and slower than
        # the lift at first, so the sole rises before it moves over the stair edge
        smooth = sig * sig * sig * (10 - 15 * sig + 6 * sig * sig)
    else:  # cubic: less peak speed, less work
        smooth = 3 * sig * sig - 2 * sig * sig * sig
    # from where the last step left the rear foot to the landing (steady: -L..L, -psi..psi)
    xf = -s.rear_L + (s.L + s.rear_L) * smooth
    yaw = -s.rear_turn + (s.turn + s.rear_turn) * smooth
    c, sn = ops.cos(0.5 * yaw), ops.sin(0.5 * yaw)
    yf = -2 * s.d
    h = 0.5 * span
    peak = s.peak_base + P[8]
    z, _, _ = _three_knot(-s.rise, 0.0, peak, s.rise, 0.0, h, t - td1, seg == 1)
    cy, sy = math.cos(-s.slope), math.sin(-s.slope)
    cz, sz = ops.cos(yaw), ops.sin(yaw)
    ry = sp.rot(1, cy, sy)
    rz = sp.rot(2, cz, sz)
    return (c * xf - sn * yf, sn * xf + c * yf, z), sp.matmul(rz, ry)


def _const_mat(m: np.ndarray) -> Mat:
    return tuple(sp.const_vec(r) for r in m)  # type: ignore[return-value]


def ankle_of(s: StepSetup, sole: Vec, rot: Mat) -> Vec:
    return sp.add(sole, sp.scale(sp.column(rot, 2), s.model.ankle_height))


def joint_angles(ops: Ops, s: StepSetup, P: list[Any], seg: int, t: Any) -> tuple[list, list]:
    """The 14 joint angles at t and the two legs' hip-ankle distances."""
    m = s.model
    pel = pelvis(ops, s, P, seg, t)
    hip_l = sp.add(pel.p, sp.matvec(pel.R, m.links[1].offset))
    hip_r = sp.add(pel.p, sp.matvec(pel.R, m.links[7].offset))
    st_rot: Mat = tuple(sp.const_vec(r) for r in s.stance.rotation)  # type: ignore[assignment]
    st_ankle = ankle_of(s, sp.const_vec(s.stance.sole), st_rot)
    sw_sole, sw_rot = swing_foot(ops, s, P, seg, t)
    q_l, d_l = dy.leg_ik(ops, m, hip_l, pel.R, st_ankle, st_rot)
    q_r, d_r = dy.right_leg_ik(ops, m, hip_r, pel.R, ankle_of(s, sw_sole, sw_rot), sw_rot)
    return [*q_l, *q_r, s.lean, 0.0], [d_l, d_r]


def stance_share(s: StepSetup, P: list[Any], seg: int, t: Any) -> Any:
    """Share of the ground reaction on the stance foot: 1/2 -> 1 over DSP1, 1 over SSP,
    1 -> 1/2 over DSP2 (a C1 ramp; the double support around a step change is one ramp 0->1)."""
    _, td1, _, td2, tc = knots(s, P[0])
    if seg in (1, 2):
        return 1.0
    u = t / td1 if seg == 0 else (t - td2) / (tc - td2)
    ramp = 3 * u * u - 2 * u * u * u
    return 0.5 + 0.5 * ramp if seg == 0 else 1.0 - 0.5 * ramp


def terrain_height(ops: Ops, s: StepSetup, x: Any) -> Any:
    """Ground height under x (stance frame): flat, slope or treads one step long."""
    if s.stairs:
        return s.rise * ops.floor((x - s.tread_offset) / s.L + 0.5)
    return x * math.tan(s.slope)


def sample(ops: Ops, s: StepSetup, P: list[Any], seg: int, u: Any) -> dict[str, Any]:
    """Everything at the point u in [0, 1] of segment `seg`: joint motion, torques, ZMP."""
    ta, tb = segment_span(s, P[0], seg)
    t = ta + u * (tb - ta)
    m = s.model
    q, dist = joint_angles(ops, s, P, seg, t)
    q_minus, _ = joint_angles(ops, s, P, seg, t - FD_STEP)
    q_plus, _ = joint_angles(ops, s, P, seg, t + FD_STEP)
    qd = [(a - b) / (2 * FD_STEP) for a, b in zip(q_plus, q_minus, strict=True)]
    qdd = [
        (a - 2 * c + b) / (FD_STEP * FD_STEP) for a, b, c in zip(q_plus, q_minus, q, strict=True)
    ]
    pel = pelvis(ops, s, P, seg, t)
    dyn = dy.rnea(ops, m, pel.R, pel.w, pel.a, pel.alpha, q, qd, qdd)
    support = s.supports[PHASES[seg]]
    z = zmp(ops, support, pel.p, dyn.f0, dyn.n0)
    tau = list(dyn.tau)
    lam = stance_share(s, P, seg, t)
    st_rot = _const_mat(s.stance.rotation)
    st_sole = sp.const_vec(s.stance.sole)
    feet = [(LEFT_FOOT_LINK, st_sole, st_rot, lam)]
    if seg in (0, 3):
        other = s.lift_off if seg == 0 else s.landing
        feet.append(
            (RIGHT_FOOT_LINK, sp.const_vec(other.sole), _const_mat(other.rotation), 1.0 - lam)
        )
        mean = sp.add(sp.scale(feet[0][1], lam), sp.scale(feet[1][1], 1.0 - lam))
    else:
        mean = st_sole
    for link, sole, rot, share in feet:
        point = sp.add(sole, sp.sub(z.world, mean))
        corr = dy.contact_torques(
            m,
            dyn,
            link,
            rot,
            ankle_of(s, sole, rot),
            sp.scale(dyn.f0, share),
            point,
            sp.scale(z.moment, share),
        )
        for j, v in corr.items():
            tau[j] = tau[j] - v
    out: dict[str, Any] = {
        "t": t,
        "q": q,
        "qd": qd,
        "tau": tau,
        "zmp": list(z.local),
        "zmp_world": list(z.world),
        "margin": z.margin,
        "fn": z.normal_force,
        "ft": z.tangential_force,
        "reach": dist,
        "pelvis": list(pel.p),
        "pelvis_yaw": pel.yaw,
        "stance_share": lam,
    }
    if ops is sp.NP:  # for drawing and the walk's reference; not needed by IPOPT
        out["com"] = list(dy.centre_of_mass(m, dy.forward_kinematics(ops, m, pel.p, pel.R, q)))
    if seg in (1, 2):
        sole, rot = swing_foot(ops, s, P, seg, t)
        ankle = ankle_of(s, sole, rot)
        gaps = []
        for corner in m.sole_corners():
            pt = sp.add(ankle, sp.matvec(rot, sp.const_vec(corner)))
            gaps.append(pt[2] - terrain_height(ops, s, pt[0]))
            if s.stairs:  # toes look ahead, heels behind: a stair edge close by counts
                ahead = EDGE_MARGIN if corner[0] > 0 else -EDGE_MARGIN
                gaps.append(pt[2] - terrain_height(ops, s, pt[0] + ahead))
        gap = gaps[0]
        for g in gaps[1:]:
            gap = ops.fmin(gap, g)
        out["gap"] = gap
        out["gaps"] = gaps
    return out


def segment_points(n: int) -> np.ndarray:
    """Midpoints of n equal parts of [0, 1] (never on a knot)."""
    return (np.arange(n) + 0.5) / n


@dataclass
class StepArrays:
    """A whole population's step, sampled: arrays (pop, n, ...) in time order, `w` the
    midpoint-rule weights (pop, n), `ssp` which samples are in single support."""

    t: np.ndarray
    w: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    zmp: np.ndarray
    zmp_world: np.ndarray
    margin: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    reach: np.ndarray
    gap: np.ndarray  # (pop, n_ssp)
    com: np.ndarray
    pelvis: np.ndarray
    pelvis_yaw: np.ndarray
    phase: np.ndarray  # (n,) phase index 0 dsp1, 1 ssp, 2 dsp2
    stance_share: np.ndarray

    @property
    def power(self) -> np.ndarray:
        return self.tau * self.qd

    def work(self) -> np.ndarray:
        """W = sum_i int |tau_i qd_i| dt per individual, J."""
        return np.einsum("pn,pnj->p", self.w, np.abs(self.power))


def evaluate(s: StepSetup, X: np.ndarray, samples: tuple[int, ...] | None = None) -> StepArrays:
    """The whole step of every row of X (pop, 9), vectorised with numpy."""
    X = np.atleast_2d(np.asarray(X, float))
    P = [X[:, k : k + 1] for k in range(X.shape[1])]
    counts = samples or s.samples
    parts = []
    with np.errstate(invalid="ignore", divide="ignore"):
        for seg, n in enumerate(counts):
            u = segment_points(n)[None, :]
            out = sample(sp.NP, s, P, seg, u)
            ta, tb = segment_span(s, P[0], seg)
            out["w"] = np.broadcast_to((tb - ta) / n, (len(X), n))
            parts.append(out)
    pop = len(X)

    def cat(key: str, width: int | None = None) -> np.ndarray:
        arrs = []
        for out in parts:
            v = out[key]
            if isinstance(v, list):
                arrs.append(np.stack([np.broadcast_to(c, out["t"].shape) for c in v], axis=-1))
            else:
                arrs.append(np.broadcast_to(v, out["t"].shape))
        return np.concatenate(arrs, axis=1).astype(float)

    phase = np.concatenate([np.full(n, [0, 1, 1, 2][seg]) for seg, n in enumerate(counts)])
    gap = np.concatenate(
        [np.broadcast_to(parts[k]["gap"], parts[k]["t"].shape) for k in (1, 2)], axis=1
    )
    return StepArrays(
        t=cat("t"),
        w=cat("w"),
        q=cat("q"),
        qd=cat("qd"),
        tau=cat("tau"),
        zmp=cat("zmp"),
        zmp_world=cat("zmp_world"),
        margin=cat("margin"),
        fn=cat("fn"),
        ft=cat("ft"),
        reach=cat("reach"),
        gap=np.asarray(gap, float).reshape(pop, -1),
        com=cat("com"),
        pelvis=cat("pelvis"),
        pelvis_yaw=cat("pelvis_yaw"),
        phase=phase,
        stance_share=cat("stance_share"),
    )


def evaluate_at(s: StepSetup, x: np.ndarray, times: np.ndarray) -> dict[str, np.ndarray]:
    """One gait (P = x) at given times within [0, T] (the walk's control instants): q, qd,
    tau (n, 14), zmp_world, pelvis (n, 3), pelvis_yaw, com, stance_share (n,)."""
    x = np.asarray(x, float)
    P = [np.float64(v) for v in x]
    times = np.clip(np.asarray(times, float), 0.0, s.T)
    k = knots(s, x[0])
    seg = np.clip(np.searchsorted(np.asarray(k[1:4]), times, side="right"), 0, 3)
    keys = ("q", "qd", "tau", "zmp_world", "pelvis", "com")
    out = {key: np.zeros((len(times), 14 if key in ("q", "qd", "tau") else 3)) for key in keys}
    out["pelvis_yaw"] = np.zeros(len(times))
    out["stance_share"] = np.zeros(len(times))
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(4):
            mask = seg == j
            if not np.any(mask):
                continue
            ta, tb = k[j], k[j + 1]
            u = (times[mask] - ta) / (tb - ta)
            res = sample(sp.NP, s, P, j, u)
            for key in keys:
                out[key][mask] = np.column_stack([np.broadcast_to(c, u.shape) for c in res[key]])
            out["pelvis_yaw"][mask] = np.broadcast_to(res["pelvis_yaw"], u.shape)
            out["stance_share"][mask] = np.broadcast_to(res["stance_share"], u.shape)
    return out
