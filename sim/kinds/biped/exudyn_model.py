"""The optimised step walked for several steps in Exudyn.

The robot is one floating-base `KinematicTree` (Px, Py, Pz, Rz, Ry, Rx, then the 14 joints of
`sim.kinds.biped.model`, the same description the optimiser used); each foot carries four
contact spheres at its sole's corners in a `GeneralContact` with the ground (flat, slope or
stairs as triangles). The joints follow the plan with the tree's own PD (`jointPControlVector`,
`jointDControlVector`) and the planned torques as feed-forward (`jointForceVector`); the
offsets are set once per control step by `controller(step, t, obs) -> action` (default: the
plan), so an external agent can drive the robot in lock step. Integration: explicit (Euler or
RK44) with small steps, so Exudyn does the work and Python only runs at control instants.

Measured per control step: base pose, joint angles, link points, centre of mass, the centre
of pressure of the contact spheres (normal forces from their penetration, the contact law of
`GeneralContact`: stiffnesses and dampings of sphere and triangle in series) against the
planned ZMP, contact forces per foot, and the torques the joints applied (PD + feed-forward)
against the plan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import gait
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.config import BipedConfig, SlopeTerrain, StairsTerrain
from sim.kinds.biped.model import (
    LEFT_FOOT_LINK,
    N_JOINTS,
    RIGHT_FOOT_LINK,
    BipedModel,
    build_model,
)

Controller = Callable[[int, float, dict[str, Any]], dict[str, Any]]
N_BASE = 6
BASE_TYPES = ("PrismaticX", "PrismaticY", "PrismaticZ", "RevoluteZ", "RevoluteY", "RevoluteX")
AXIS_TYPES = ("RevoluteX", "RevoluteY", "RevoluteZ")
FEET = {"left": LEFT_FOOT_LINK, "right": RIGHT_FOOT_LINK}


# -- the plan over several steps --------------------------------------------------------------
@dataclass
class Plan:
    """The planned walk sampled at the control instants (world frame)."""

    t: np.ndarray
    q: np.ndarray  # (n, 14)
    qd: np.ndarray
    tau: np.ndarray
    zmp: np.ndarray  # (n, 3)
    pelvis: np.ndarray  # (n, 3)
    pelvis_yaw: np.ndarray
    com: np.ndarray
    stance: np.ndarray  # (n,) 0 left, 1 right foot in stance
    footholds: list[dict[str, Any]]  # every foot placement: side, sole point, yaw
    pelvis_v0: np.ndarray  # initial pelvis velocity
    yaw_rate0: float


def _swap(q: np.ndarray) -> np.ndarray:
    """Joint vector of the mirror image (left and right legs swap, torso roll flips)."""
    out = np.concatenate([q[..., 6:12], q[..., 0:6], q[..., 12:14]], axis=-1)
    out[..., 13] = -out[..., 13]
    return out


def make_plan(config: BipedConfig, P: np.ndarray, steps: int, dt: float) -> Plan:
    """`steps` steps of gait P laid end to end: even steps on the left foot, odd steps the
    mirror image on the right (turning: the mirror of the step turning the other way, so the
    heading advances by the turn every step)."""
    T = config.gait.step_time
    setups = {1.0: gait.make_setup(config)}
    if config.gait.turn != 0.0:
        turned = config.model_copy(
            update={"gait": config.gait.model_copy(update={"turn": -config.gait.turn})}
        )
        setups[-1.0] = gait.make_setup(turned)
    n_per = round(T / dt)
    local_t = np.arange(n_per) * dt
    origin, heading = np.zeros(3), 0.0
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "q", "qd", "tau", "zmp")}
    parts |= {"pelvis": [], "yaw": [], "com": [], "stance": []}
    first = setups[1.0]
    footholds = [
        {"side": "right", "sole": first.lift_off.sole.tolist(), "yaw": -config.gait.turn},
        {"side": "left", "sole": [0.0, 0.0, 0.0], "yaw": 0.0},
    ]
    v0, yaw_rate0 = np.zeros(3), 0.0
    for k in range(steps):
        mirrored = k % 2 == 1
        s = setups[-1.0] if (mirrored and -1.0 in setups) else setups[1.0]
        ev = gait.evaluate_at(s, P, local_t)
        c, sn = math.cos(heading), math.sin(heading)
        rz = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        m = np.diag([1.0, -1.0, 1.0]) if mirrored else np.eye(3)
        frame = rz @ m

        def world(points: np.ndarray, frame=frame, origin=origin) -> np.ndarray:
            return origin + points @ frame.T

        sign = -1.0 if mirrored else 1.0
        q, qd, tau = ev["q"], ev["qd"], ev["tau"]
        if mirrored:
            q, qd, tau = _swap(q), _swap(qd), _swap(tau)
        parts["t"].append(k * T + local_t)
        parts["q"].append(q)
        parts["qd"].append(qd)
        parts["tau"].append(tau)
        parts["zmp"].append(world(ev["zmp_world"]))
        parts["pelvis"].append(world(ev["pelvis"]))
        parts["yaw"].append(heading + sign * ev["pelvis_yaw"])
        parts["com"].append(world(ev["com"]))
        parts["stance"].append(np.full(n_per, 1 if mirrored else 0))
        if k == 0:
            pel = gait.pelvis(sp.NP, s, [np.float64(v) for v in P], 0, 0.0)
            v0 = np.asarray(pel.v, float)
            yaw_rate0 = float(pel.w[2])
        landing = world(s.landing.sole[None])[0]
        land_yaw = heading + sign * s.turn
        footholds.append(
            {"side": "left" if mirrored else "right", "sole": landing.tolist(), "yaw": land_yaw}
        )
        origin, heading = landing, heading + sign * s.turn
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return Plan(
        t=cat["t"],
        q=cat["q"],
        qd=cat["qd"],
        tau=cat["tau"],
        zmp=cat["zmp"],
        pelvis=cat["pelvis"],
        pelvis_yaw=cat["yaw"],
        com=cat["com"],
        stance=cat["stance"].astype(int),
        footholds=footholds,
        pelvis_v0=v0,
        yaw_rate0=yaw_rate0,
    )


# -- ground -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Ground:
    """The terrain as triangles, and its height (for penetrations)."""

    points: np.ndarray
    triangles: np.ndarray
    kind: str
    slope: float = 0.0
    tread: float = 1.0
    rise: float = 0.0

    def height(self, x: np.ndarray) -> np.ndarray:
        if self.kind == "stairs":
            return self.rise * np.floor(np.asarray(x) / self.tread + 0.5)
        return np.asarray(x) * math.tan(self.slope)


def make_ground(config: BipedConfig, steps: int) -> Ground:
    L, t = config.gait.step_length, config.terrain
    reach = (steps + 3) * L + 1.0
    if isinstance(t, StairsTerrain):
        pts, tris = [], []
        w = 2.0
        for k in range(-3, steps + 3):
            x0, x1, z = (k - 0.5) * L, (k + 0.5) * L, k * t.height
            b = len(pts)
            pts += [[x0, -w, z], [x1, -w, z], [x1, w, z], [x0, w, z]]
            tris += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
            # the riser from this tread to the next (faces the walker going up)
            z1 = (k + 1) * t.height
            b = len(pts)
            lo, hi = min(z, z1), max(z, z1)
            pts += [[x1, -w, lo], [x1, w, lo], [x1, w, hi], [x1, -w, hi]]
            if t.height >= 0:
                tris += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
            else:
                tris += [[b, b + 2, b + 1], [b, b + 3, b + 2]]
        return Ground(np.array(pts, float), np.array(tris, int), "stairs", 0.0, L, t.height)
    slope = t.angle if isinstance(t, SlopeTerrain) else 0.0
    x0, x1, w = -2.0, reach, reach
    h = math.tan(slope)
    pts = np.array([[x0, -w, x0 * h], [x1, -w, x1 * h], [x1, w, x1 * h], [x0, w, x0 * h]])
    return Ground(pts, np.array([[0, 1, 2], [0, 2, 3]]), "slope" if slope else "flat", slope)


# -- the Exudyn model ---------------------------------------------------------------------------
def mass_matrix(model: BipedModel, q: np.ndarray) -> np.ndarray:
    """Generalised mass matrix of the floating robot (pelvis linear and angular acceleration,
    then the 14 joints) at joint angles q, pelvis upright: columns of Newton-Euler with unit
    accelerations, no gravity, at rest."""
    n = N_BASE + N_JOINTS
    M = np.zeros((n, n))
    zero = [0.0] * N_JOINTS
    for c in range(n):
        e = np.zeros(n)
        e[c] = 1.0
        dyn = dy.rnea(
            sp.NP,
            model,
            sp.I3,
            sp.ZERO,
            tuple(e[0:3]),
            tuple(e[3:6]),
            list(q),
            zero,
            list(e[N_BASE:]),
            gravity=sp.ZERO,
        )
        M[:, c] = np.concatenate([dyn.f0, dyn.n0, dyn.tau])
    return 0.5 * (M + M.T)


def joint_gains(
    model: BipedModel, q: np.ndarray, bandwidth: float, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """PD gains per joint: stiffness for `bandwidth` with the whole robot hanging on the joint
    (a stance ankle), damping for a damping ratio of 0.7 on that, both capped so that explicit
    RK44 with step h stays stable on the joint's own effective inertia with the rest of the
    floating robot free (1 / (M^-1)_jj), where the lightest links are."""
    Minv = np.linalg.inv(mass_matrix(model, q))
    own = 1.0 / np.diag(Minv)[N_BASE:]
    body = model.mass * (model.thigh + model.shank) ** 2
    stiff = np.minimum(0.25 * body * bandwidth**2, 0.25 * own / h**2)
    damp = np.minimum(2 * 0.7 * np.sqrt(stiff * 0.25 * body), 0.5 * own / h)
    return stiff, damp


@dataclass
class World:
    mbs: Any
    sc: Any
    tree: int
    node: int
    spheres: dict[str, list[int]]  # marker numbers per foot
    ground: Ground
    signs: np.ndarray  # Exudyn coordinate = sign * joint angle
    stiffness: np.ndarray
    damping: np.ndarray
    k_eff: float
    d_eff: float
    radius: float


def build_world(config: BipedConfig, model: BipedModel, plan: Plan, steps: int) -> World:
    v = config.verify
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    n = N_BASE + N_JOINTS
    types = [getattr(exu.JointType, t) for t in BASE_TYPES]
    parents = [-1, 0, 1, 2, 3, 4]
    offsets = [[0.0, 0.0, 0.0]] * N_BASE
    masses = [0.0] * (N_BASE - 1)
    inertias = [np.zeros((3, 3))] * (N_BASE - 1)
    coms = [[0.0, 0.0, 0.0]] * (N_BASE - 1)
    pelvis = model.links[0]
    masses.append(pelvis.mass)
    inertias.append(np.diag(pelvis.inertia))
    coms.append(list(pelvis.com))
    signs = np.ones(N_JOINTS)
    for i, link in enumerate(model.links[1:], start=1):
        types.append(getattr(exu.JointType, AXIS_TYPES[link.axis]))
        parents.append(N_BASE - 1 + link.parent)
        offsets.append(list(link.offset))
        masses.append(link.mass)
        inertias.append(np.diag(link.inertia))
        coms.append(list(link.com))
        signs[i - 1] = link.sign
    stiff, damp = joint_gains(model, plan.q[0], v.bandwidth, v.step_size)
    base0 = [*plan.pelvis[0], plan.pelvis_yaw[0], 0.0, 0.0]
    q0 = np.concatenate([base0, signs * plan.q[0]])
    v_base = [*plan.pelvis_v0, plan.yaw_rate0, 0.0, 0.0]
    qd0 = np.concatenate([v_base, signs * plan.qd[0]])
    node = mbs.AddNode(
        eii.NodeGenericODE2(
            referenceCoordinates=[0.0] * n,
            initialCoordinates=q0.tolist(),
            initialCoordinates_t=qd0.tolist(),
            numberOfODE2Coordinates=n,
        )
    )
    tree = mbs.AddObject(
        eii.ObjectKinematicTree(
            nodeNumber=node,
            jointTypes=types,
            linkParents=parents,
            jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
            jointOffsets=exu.Vector3DList(offsets),
            linkInertiasCOM=exu.Matrix3DList(inertias),
            linkCOMs=exu.Vector3DList(coms),
            linkMasses=masses,
            gravity=list(dy.GRAVITY),
            jointPControlVector=[0.0] * N_BASE + stiff.tolist(),
            jointDControlVector=[0.0] * N_BASE + damp.tolist(),
            jointPositionOffsetVector=q0.tolist(),
            jointVelocityOffsetVector=qd0.tolist(),
            jointForceVector=[0.0] * N_BASE + (signs * plan.tau[0]).tolist(),
        )
    )
    ground = make_ground(config, steps)
    g_node = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    m_ground = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=g_node))
    gc = mbs.AddGeneralContact()
    gc.sphereSphereContact = False
    gc.frictionProportionalZone = v.friction_zone
    gc.SetFrictionPairings(config.terrain.mu * np.eye(1))
    lo = ground.points.min(axis=0) - 1.0
    hi = ground.points.max(axis=0) + 1.0
    hi[2] = max(hi[2], lo[2] + 2.0)
    gc.SetSearchTreeBox(pMin=lo, pMax=hi)
    cells = max(1, min(64, int((hi[0] - lo[0]) / 0.25)))
    gc.SetSearchTreeCellSize(numberOfCells=[cells, 4, 1])
    gc.AddTrianglesRigidBodyBased(
        rigidBodyMarkerIndex=m_ground,
        contactStiffness=v.contact_stiffness,
        contactDamping=v.contact_damping,
        frictionMaterialIndex=0,
        pointList=ground.points.tolist(),
        triangleList=ground.triangles.tolist(),
        staticTriangles=True,
    )
    r = v.sphere_radius
    spheres: dict[str, list[int]] = {}
    for side, link in FEET.items():
        spheres[side] = []
        for corner in model.sole_corners():
            local = (corner + np.array([0.0, 0.0, r])).tolist()
            mk = mbs.AddMarker(
                eii.MarkerKinematicTreeRigid(
                    objectNumber=tree, linkNumber=N_BASE - 1 + link, localPosition=local
                )
            )
            gc.AddSphereWithMarker(
                mk,
                radius=r,
                contactStiffness=v.contact_stiffness,
                contactDamping=v.contact_damping,
                frictionMaterialIndex=0,
            )
            spheres[side].append(mk)
    mbs.Assemble()
    k = v.contact_stiffness
    return World(
        mbs=mbs,
        sc=sc,
        tree=tree,
        node=node,
        spheres=spheres,
        ground=ground,
        signs=signs,
        stiffness=stiff,
        damping=damp,
        k_eff=0.5 * k,
        d_eff=0.5 * v.contact_damping,
        radius=r,
    )


# -- controllers ------------------------------------------------------------------------------
class PlannedController:
    """The default controller: the optimised plan, step by step (targets, rates, torques)."""

    def __init__(self, plan: Plan):
        self.plan = plan

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        k = min(step, len(self.plan.t) - 1)
        return {
            "joint_targets": self.plan.q[k].tolist(),
            "joint_velocities": self.plan.qd[k].tolist(),
            "joint_torques": self.plan.tau[k].tolist(),
        }


# -- the walk ---------------------------------------------------------------------------------
@dataclass
class WalkResult:
    records: list[dict[str, Any]]
    summary: dict[str, Any]
    plan: Plan
    footholds: list[dict[str, Any]] = field(default_factory=list)


def _quaternion(yaw: float, pitch: float, roll: float) -> list[float]:
    """(w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, spi = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return [
        cr * cp * cy + sr * spi * sy,
        sr * cp * cy - cr * spi * sy,
        cr * spi * cy + sr * cp * sy,
        cr * cp * sy - sr * spi * cy,
    ]


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, spi = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1.0]])
    ry = np.array([[cp, 0, spi], [0, 1.0, 0], [-spi, 0, cp]])
    rx = np.array([[1.0, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def walk(
    config: BipedConfig,
    P: np.ndarray,
    controller: Controller | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> WalkResult:
    """Walk `config.verify.steps` steps of gait P; one record per control step."""
    v = config.verify
    model = build_model(config)
    dt = v.control_dt
    plan = make_plan(config, np.asarray(P, float), v.steps, dt)
    world = build_world(config, model, plan, v.steps)
    ctrl = controller or PlannedController(plan)
    mbs, h = world.mbs, v.step_size
    n_ctrl = len(plan.t)
    every = max(1, round(dt / h))
    records: list[dict[str, Any]] = []
    failure: list[BaseException] = []
    state = {"step": 0, "calls": 0}
    stats = _Stats(model, plan, config)

    def control() -> bool:
        k = state["step"]
        t = k * dt
        obs, rec = _observe(world, model, plan, k, t)
        stats.add(rec, k)
        if on_record is not None:
            on_record(rec)
        records.append(rec)
        if k >= n_ctrl or stats.fallen:
            return False
        action = ctrl(k, t, obs)
        _apply(world, action)
        rec["targets"] = [float(x) for x in action["joint_targets"]]
        state["step"] = k + 1
        return True

    def pre_step(mbs_, t_end: float) -> bool:
        state["calls"] += 1
        if (state["calls"] - 1) % every:
            return True
        try:
            return control()
        except BaseException as exc:  # re-raised after the solver stops
            failure.append(exc)
            return False

    mbs.SetPreStepUserFunction(pre_step)
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 1e9
    n_steps = (n_ctrl + 1) * every
    ss.timeIntegration.numberOfSteps = n_steps
    ss.timeIntegration.endTime = n_steps * h
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.explicit.computeEndOfStepAccelerations = False
    ss.show.computationTime = False
    ss.parallel.numberOfThreads = 1
    wall = time.perf_counter()
    solver = (
        exu.DynamicSolverType.ExplicitEuler
        if v.integrator == "euler"
        else exu.DynamicSolverType.RK44
    )
    ok = bool(mbs.SolveDynamic(ss, solverType=solver))
    wall = time.perf_counter() - wall
    if failure:
        raise failure[0]
    sim_time = records[-1]["t"] if records else 0.0
    summary = stats.summary(ok, sim_time, wall)
    return WalkResult(records=records, summary=summary, plan=plan, footholds=plan.footholds)


def _apply(world: World, action: dict[str, Any]) -> None:
    s = world.signs
    q = np.asarray(action["joint_targets"], float)
    if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError(f"joint_targets must be {N_JOINTS} finite numbers")
    qd = np.asarray(action.get("joint_velocities", np.zeros(N_JOINTS)), float)
    tau = np.asarray(action.get("joint_torques", np.zeros(N_JOINTS)), float)
    mbs, tree = world.mbs, world.tree
    zero = [0.0] * N_BASE
    mbs.SetObjectParameter(tree, "jointPositionOffsetVector", zero + (s * q).tolist())
    mbs.SetObjectParameter(tree, "jointVelocityOffsetVector", zero + (s * qd).tolist())
    mbs.SetObjectParameter(tree, "jointForceVector", zero + (s * tau).tolist())


def _observe(
    world: World, model: BipedModel, plan: Plan, k: int, t: float
) -> tuple[dict[str, Any], dict[str, Any]]:
    mbs = world.mbs
    u = np.asarray(mbs.GetNodeOutput(world.node, exu.OutputVariableType.Coordinates), float)
    ud = np.asarray(mbs.GetNodeOutput(world.node, exu.OutputVariableType.Coordinates_t), float)
    base, q = u[:N_BASE], world.signs * u[N_BASE:]
    qd = world.signs * ud[N_BASE:]
    rot = _rotation(base[3], base[4], base[5])
    kin = dy.forward_kinematics(sp.NP, model, tuple(base[:3]), tuple(map(tuple, rot)), list(q))
    com = np.asarray(dy.centre_of_mass(model, kin), float)
    feet: dict[str, Any] = {}
    total_f, moment_pts, fz_all = np.zeros(3), np.zeros(3), 0.0
    for side, markers in world.spheres.items():
        f_side, pts = np.zeros(3), []
        for mk in markers:
            p = np.asarray(mbs.GetMarkerOutput(mk, exu.OutputVariableType.Position), float)
            vel = np.asarray(mbs.GetMarkerOutput(mk, exu.OutputVariableType.Velocity), float)
            pen = float(world.ground.height(p[0])) + world.radius - p[2]
            fz = max(0.0, world.k_eff * pen - world.d_eff * vel[2]) if pen > 0 else 0.0
            f_side[2] += fz
            pts.append((p - np.array([0, 0, world.radius]), fz, pen))
        for p, fz, _ in pts:
            moment_pts += p * fz
            fz_all += fz
        feet[side] = {
            "force": f_side.tolist(),
            "penetration": max(pen for _, _, pen in pts),
            "spheres": [float(fz) for _, fz, _ in pts],
        }
        total_f += f_side
    cop = (moment_pts / fz_all).tolist() if fz_all > 1e-6 else None
    kp = min(k, len(plan.t) - 1)
    applied = (
        world.signs
        * np.asarray(mbs.GetObjectParameter(world.tree, "jointForceVector"), float)[N_BASE:]
    )
    target = (
        world.signs
        * np.asarray(mbs.GetObjectParameter(world.tree, "jointPositionOffsetVector"), float)[
            N_BASE:
        ]
    )
    vtarget = (
        world.signs
        * np.asarray(mbs.GetObjectParameter(world.tree, "jointVelocityOffsetVector"), float)[
            N_BASE:
        ]
    )
    torque = applied + world.stiffness * (target - q) + world.damping * (vtarget - qd)
    points = {
        name: [float(c) for c in kin.p[i]] for i, name in enumerate(lk.name for lk in model.links)
    }
    sole_pts = {}
    for side, link in FEET.items():
        r_f = np.asarray(kin.R[link], float)
        sole_pts[side] = (np.asarray(kin.p[link], float) + model.sole_corners() @ r_f.T).tolist()
    rec = {
        "t": t,
        "base": {
            "position": [float(x) for x in base[:3]],
            "quaternion": _quaternion(base[3], base[4], base[5]),
            "yaw_pitch_roll": [float(x) for x in base[3:]],
        },
        "q": [float(x) for x in q],
        "qd": [float(x) for x in qd],
        "torque": [float(x) for x in torque],
        "planned_torque": [float(x) for x in plan.tau[kp]],
        "planned_q": [float(x) for x in plan.q[kp]],
        "links": points,
        "soles": sole_pts,
        "com": com.tolist(),
        "cop": cop,
        "zmp_planned": [float(x) for x in plan.zmp[kp]],
        "contact_force": total_f.tolist(),
        "feet": feet,
        "stance": "left" if plan.stance[kp] == 0 else "right",
    }
    obs = {
        "t": t,
        "joints": {"q": rec["q"], "qd": rec["qd"]},
        "base": rec["base"],
        "contacts": {side: feet[side]["force"] for side in feet},
    }
    return obs, rec


class _Stats:
    """Running measures of the walk for its summary."""

    def __init__(self, model: BipedModel, plan: Plan, config: BipedConfig):
        self.model, self.plan, self.config = model, plan, config
        self.z0 = float(plan.pelvis[0, 2] - 0.0)
        self.fallen = False
        self.fall_time: float | None = None
        self.cop_err: list[float] = []
        self.torque_err: list[float] = []
        self.torque_ref: list[float] = []
        self.q_err: list[float] = []
        self.max_pen = 0.0
        self.impulse = 0.0
        self.com: list[np.ndarray] = []
        self.times: list[float] = []
        self.pelvis_err: list[float] = []

    def add(self, rec: dict[str, Any], k: int) -> None:
        dt = self.config.verify.control_dt
        kp = min(k, len(self.plan.t) - 1)
        base = np.asarray(rec["base"]["position"])
        ground = 0.0
        height = base[2] - float(self.plan.pelvis[kp, 2]) + self.z0 - ground
        if (
            height < self.config.verify.fall_height * self.z0
            or abs(rec["base"]["yaw_pitch_roll"][1]) > 0.8
            or abs(rec["base"]["yaw_pitch_roll"][2]) > 0.8
        ):
            if not self.fallen:
                self.fallen, self.fall_time = True, rec["t"]
        self.pelvis_err.append(float(np.linalg.norm(base - self.plan.pelvis[kp])))
        if rec["cop"] is not None:
            self.cop_err.append(
                float(np.linalg.norm(np.asarray(rec["cop"])[:2] - self.plan.zmp[kp, :2]))
            )
        tq, tp = np.asarray(rec["torque"]), np.asarray(rec["planned_torque"])
        self.torque_err.append(float(np.sqrt(np.mean((tq - tp) ** 2))))
        self.torque_ref.append(float(np.sqrt(np.mean(tp**2))))
        self.q_err.append(float(np.max(np.abs(np.asarray(rec["q"]) - self.plan.q[kp]))))
        self.max_pen = max(self.max_pen, *(float(f["penetration"]) for f in rec["feet"].values()))
        self.impulse += float(rec["contact_force"][2]) * dt
        self.com.append(np.asarray(rec["com"]))
        self.times.append(rec["t"])

    def summary(self, ok: bool, sim_time: float, wall: float) -> dict[str, Any]:
        m, g = self.model.mass, 9.81
        com = np.array(self.com)
        t = np.array(self.times)
        # vertical momentum balance: contact impulse - weight x time = change of m v_z
        vz = np.gradient(com[:, 2], t) if len(t) > 2 else np.zeros(len(t))
        span = t[-1] - t[0] if len(t) > 1 else 0.0
        momentum_gap = (self.impulse - m * g * span - m * (vz[-1] - vz[0])) / max(
            m * g * span, 1e-9
        )
        walked = float(np.linalg.norm(com[-1, :2] - com[0, :2])) if len(com) else 0.0
        planned = float(np.linalg.norm(self.plan.com[-1, :2] - self.plan.com[0, :2]))
        return {
            "solver_ok": ok,
            "fell": self.fallen,
            "fall_time": self.fall_time,
            "steps": self.config.verify.steps,
            "sim_time": sim_time,
            "wall_time": wall,
            "real_time_factor": sim_time / wall if wall > 0 else None,
            "distance": walked,
            "planned_distance": planned,
            "pelvis_error_max": float(max(self.pelvis_err)) if self.pelvis_err else None,
            "cop_vs_zmp_mean": float(np.mean(self.cop_err)) if self.cop_err else None,
            "cop_vs_zmp_max": float(np.max(self.cop_err)) if self.cop_err else None,
            "torque_rms_error": float(np.mean(self.torque_err)),
            "torque_rms_plan": float(np.mean(self.torque_ref)),
            "joint_error_max": float(max(self.q_err)),
            "max_penetration": self.max_pen,
            "vertical_impulse_error": float(momentum_gap),
        }
