"""Exudyn verification of a planar grasp: squeeze, disturb, and watch whether the object stays put.

Model
-----
* The object is a planar rigid body (``NodeRigidBody2D`` + ``ObjectRigidBody2D``, coordinates
  x, y, theta of its centroid), no gravity (the grasp lies in a horizontal plane). Its node starts
  at the world origin with theta = 0, so the node coordinates *are* the pose relative to the start.
* Its boundary is given to Exudyn as the side walls of the polygon extruded to a prism
  (two triangles per edge, outward normals, no caps: the fingers stay in the mid plane z = 0).
* Each finger is a small sphere fixed to the ground, placed outside the object so that it touches
  the boundary point along the given inward normal. Fingers and walls are contact partners in one
  Exudyn ``GeneralContact``: linear penalty ``k*penetration + d*penetration_rate`` along the contact
  normal, Coulomb friction regularised below ``frictionProportionalZone`` when ``mu`` is given,
  frictionless when ``mu`` is None (or 0).
* Preload: if there are penetrations ``delta_i >= 0`` (not all zero) whose normal forces
  ``k*delta_i*n_i`` are in equilibrium (force and moment), the fingers are pushed into the object by
  those depths, scaled so that the largest finger force is ``settings.preload`` (default: the
  disturbance force, or torque/circumradius if larger). The most even such squeeze is found by a
  small LP. If there is none (e.g. all fingers on one side, or three frictional fingers whose
  normals do not meet in one point), the fingers just touch. Limitation: a squeeze that needs
  tangential (friction) components cannot be set up at rest, because the regularised friction is
  zero at zero slip; such frictional grasps are verified unsqueezed and will usually fail.
* Disturbance: forces of magnitude F in ``directions`` equally spaced directions, then torques +T
  and -T, all at the centroid; in each phase of ``phase_s`` the load is raised with a cosine ramp
  over the first 30 %, held for 40 % and released over the last 30 %.
* A light viscous damping to ground (time constant ``GROUND_DAMPING_TIME``) bounds an escaping
  object: it drifts away at a finite speed instead of flying off, and its displacement simply
  grows beyond the tolerance.

Design choice: Exudyn-native contact (GeneralContact sphere-triangle), integrated with the explicit
RK44 solver. All contact forces are evaluated in C++ at every Runge-Kutta stage; the only Python
per step is a pre-step function that sets the (open-loop, prescribed) disturbance load, which is
evaluated at the middle of the step, so the known "pre-step forces act one step late" problem of
state feedback does not arise (the load does not depend on the state). A load user function (option
b) would have cost a Python call per stage per load. A 2D node has no algebraic equations, so an
explicit solver is possible. The solver step is ``settings.step`` unless the contact stiffness or
the regularised friction would make RK44 unstable, then it is reduced automatically
(`VerifyResult` samples are still every ``output_period``).

Contact forces per finger are not exposed per contact pair by GeneralContact, so they are recomputed
after the run from the stored pose and velocity with exactly the law Exudyn applies (series
stiffness of the two partners, parallel damping, regularised Coulomb friction based on the total
normal force including damping, see ``CContact.cpp``). Note that Exudyn does not clip the damping
term, so a fast-separating contact may pull slightly; this is reproduced, not hidden.

Physics note: grasps that are open at first order may still be immobilised at second order by
the boundary curvature relative to the fingers (Rimon-Burdick): two collinear opposing pairs
through the centroid of a rectangle, or three frictionless fingers at the edge midpoints of a
triangle, cannot rotate without penetrating. With penalty contacts they resist torque with a
cubic stiffness, theta ~ (T/(k a^2))^(1/3), so they fail by rotating beyond ``rot_tol`` (about
0.1 rad for the test rectangle at T = 0.1 N m), not by escaping.

Exudyn traps hit here (1.13.6):
* GeneralContact combines stiffnesses in series and dampings in parallel (each side gets 2k, d/2).
* The friction regularisation is a viscous zone: a held tangential load creeps at
  ``v_reg * f_t/(mu f_n)``, and with an explicit solver ``v_reg`` must be large enough (or the step
  small enough) to keep ``mu*f_n/v_reg`` stable (chatter otherwise, not a blow-up).
* Spheres on position-only markers warn that friction "will not work as intended": use a rigid
  marker (``MarkerBodyRigid`` on ground) for the fingers.
* The pre-step user function is called with the END time of the step it precedes.
* Renamed parameters warn: ``ObjectRigidBody2D(mass=, inertia=)`` (not ``physicsMass``),
  ``timeIntegration.explicit.*``, ``show.computationTime``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.core.exudyn_contact import add_polygon_walls
from sim.core.exudyn_solve import solve_dynamic
from sim.core.polygon import area_and_polar_moment
from sim.core.transforms import cross2

__all__ = ["GROUND_DAMPING_TIME", "VerifyResult", "VerifySettings", "verify_grasp"]

#: time constant m/c (and I/c_rot) of the light viscous damping to ground, s
GROUND_DAMPING_TIME = 0.1
#: fraction of a phase for the ramp up (and, at the end, the release)
RAMP_FRACTION = 0.3
#: finger sphere radius relative to the object's circumradius about the centroid (halved while
#: a sphere would not fit at its point, e.g. near a concave corner, down to the minimum)
FINGER_RADIUS_FRACTION = 0.05
MIN_FINGER_RADIUS_FRACTION = 1e-3
#: smallest friction regularisation velocity, m/s (Exudyn's default)
MIN_FRICTION_ZONE = 1e-3
#: RK44 is stable for h*lambda <= 2.78 on the real axis; we keep h*lambda below this
RK_REAL_LIMIT = 2.0
#: largest h*omega for the (worst-case estimated) contact frequency
RK_OMEGA_LIMIT = 1.0
#: the step is never reduced below this fraction of settings.step for friction (v_reg grows)
MIN_STEP_FRACTION = 0.1


@dataclass(frozen=True)
class VerifySettings:
    force: float = 1.0  # N, disturbance force magnitude
    torque: float = 0.05  # N m, disturbance torque magnitude (scale with object size)
    directions: int = 8  # force directions
    phase_s: float = 0.25  # duration of one disturbance phase (ramp up, hold, release)
    stiffness: float = 1e4  # N/m contact stiffness
    damping: float = 50.0  # N s/m contact damping
    mass: float = 0.5  # kg
    inertia: float | None = None  # kg m^2, default from polygon area/mass
    step: float = 1e-3  # s (upper bound; reduced automatically if RK44 would be unstable)
    disp_tol: float = 0.005  # m
    rot_tol: float = 0.05  # rad
    output_period: float = 0.01  # s between stored samples
    preload: float | None = None  # N, largest finger force at rest; None: force; 0: none
    preload_cone: float = 0.5  # share of mu a tangential squeeze component may use
    finger_radius: float | None = None  # m, default FINGER_RADIUS_FRACTION x object radius


@dataclass(frozen=True)
class VerifyResult:
    t: np.ndarray  # (T,)
    pose: np.ndarray  # (T, 3) x, y, theta of the object relative to its start, world frame
    contact_forces: np.ndarray  # (T, k, 2) force ON the object from each finger, world frame
    wrench: np.ndarray  # (T, 3) applied disturbance fx, fy, tau
    max_displacement: float
    max_rotation: float
    passed: bool


# ---------------------------------------------------------------------------------------------
# geometry helpers


def _closest_on_edges(p: np.ndarray, a: np.ndarray, b: np.ndarray):
    """Closest points of points ``p`` (..., 2) on segments a->b (E, 2).

    Returns closest points (..., E, 2), distances (..., E) and whether the closest point is
    interior to the segment (..., E)."""
    d = b - a
    ll = np.sum(d * d, axis=-1)
    rel = p[..., None, :] - a
    s = np.sum(rel * d, axis=-1) / ll
    interior = (s > 0.0) & (s < 1.0)
    s = np.clip(s, 0.0, 1.0)
    q = a + s[..., None] * d
    dist = np.linalg.norm(p[..., None, :] - q, axis=-1)
    return q, dist, interior


def _inside_polygon(pts: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Even-odd test of points (m, 2) against polygon ``v`` (n, 2)."""
    a, b = v, np.roll(v, -1, axis=0)
    x, y = pts[:, None, 0], pts[:, None, 1]
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_int = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return np.sum(crosses & (x < x_int), axis=1) % 2 == 1


def _bad_normals(p, n, v, r, tol) -> np.ndarray:
    """Fingers whose sphere of radius r at p - r*n is not outside touching the boundary at p."""
    c = p - r * n
    q, dist, _ = _closest_on_edges(c, v, np.roll(v, -1, axis=0))
    j = np.argmin(dist, axis=1)
    idx = np.arange(len(p))
    bad = (np.linalg.norm(q[idx, j] - p, axis=1) > tol) | (np.abs(dist[idx, j] - r) > tol)
    return bad | _inside_polygon(c, v)


def _wrench_profile(t: np.ndarray, s: VerifySettings) -> np.ndarray:
    """Applied disturbance (fx, fy, tau) at times ``t``."""
    t = np.asarray(t, dtype=float)
    n_phases = s.directions + 2
    ph = np.floor(t / s.phase_s).astype(int)
    tau = t / s.phase_s - ph
    r = RAMP_FRACTION
    amp = np.where(
        tau < r,
        0.5 - 0.5 * np.cos(np.pi * tau / r),
        np.where(tau < 1.0 - r, 1.0, 0.5 + 0.5 * np.cos(np.pi * (tau - (1.0 - r)) / r)),
    )
    amp = np.where((ph >= 0) & (ph < n_phases), amp, 0.0)
    w = np.zeros((*t.shape, 3))
    is_force = ph < s.directions
    ang = 2.0 * np.pi * np.clip(ph, 0, max(s.directions - 1, 0)) / max(s.directions, 1)
    w[..., 0] = np.where(is_force, s.force * amp * np.cos(ang), 0.0)
    w[..., 1] = np.where(is_force, s.force * amp * np.sin(ang), 0.0)
    w[..., 2] = np.where(
        ph == s.directions, s.torque * amp, np.where(ph == s.directions + 1, -s.torque * amp, 0.0)
    )
    return w


def _balanced_preload(
    points: np.ndarray, normals: np.ndarray, scale: float, mu: float = 0.0, cone: float = 0.5
) -> np.ndarray:
    """Normal penetration weights w_i >= 0, max 1, of a squeeze in equilibrium.

    Each finger force is w_i*n_i + t_i*tangent_i with |t_i| <= cone*mu*w_i (inside the
    friction cone with a margin; t = 0 without friction). Maximises the smallest normal weight
    (the most even squeeze); returns zeros if only the zero squeeze balances. Only the normal
    parts are set up as penetrations: the tangential parts are built by friction once the
    object settles, which is why they must stay well inside the cone."""
    k = len(points)
    tang = np.stack([-normals[:, 1], normals[:, 0]], axis=1)
    m_n = cross2(points, normals) / scale
    m_t = cross2(points, tang) / scale
    # variables [w_1..w_k, t_1..t_k, s]; maximise s s.t. equilibrium, sum w = 1, w_i >= s,
    # |t_i| <= c*w_i
    c_mu = cone * mu
    nv = 2 * k + 1
    cost = np.zeros(nv)
    cost[-1] = -1.0
    a_eq = np.zeros((4, nv))
    a_eq[:3, :k] = np.vstack([normals[:, 0], normals[:, 1], m_n])
    a_eq[:3, k : 2 * k] = np.vstack([tang[:, 0], tang[:, 1], m_t])
    a_eq[3, :k] = 1.0
    b_eq = np.array([0.0, 0.0, 0.0, 1.0])
    eye = np.eye(k)
    zero = np.zeros((k, 1))
    a_ub = np.vstack(
        [
            np.hstack([-eye, np.zeros((k, k)), np.ones((k, 1))]),  # s - w_i <= 0
            np.hstack([-c_mu * eye, eye, zero]),  # t_i - c w_i <= 0
            np.hstack([-c_mu * eye, -eye, zero]),  # -t_i - c w_i <= 0
        ]
    )
    from scipy.optimize import linprog  # here: only the squeeze needs it

    res = linprog(
        cost,
        A_ub=a_ub,
        b_ub=np.zeros(3 * k),
        A_eq=a_eq,
        b_eq=b_eq,
        bounds=[(0.0, None)] * k + [(None, None)] * (k + 1),
        method="highs",
    )
    if res.status != 0:
        return np.zeros(k)
    w = np.clip(res.x[:k], 0.0, None)
    if np.linalg.norm(a_eq[:3] @ res.x) > 1e-9 * max(1.0, float(np.sum(w))):
        return np.zeros(k)
    return w / np.max(w)


def _validate(vertices, centroid, points, normals, mu, settings):
    v = np.asarray(vertices, dtype=float)
    c = np.asarray(centroid, dtype=float).reshape(-1)
    p = np.asarray(points, dtype=float)
    n = np.asarray(normals, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        raise ValueError("vertices must have shape (n>=3, 2)")
    if c.shape != (2,):
        raise ValueError("centroid must have shape (2,)")
    if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1 or n.shape != p.shape:
        raise ValueError("points and normals must have the same shape (k>=1, 2)")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(p)) and np.all(np.isfinite(n))):
        raise ValueError("non-finite input")
    nn = np.linalg.norm(n, axis=1)
    if np.any(nn < 1e-12):
        raise ValueError("zero normal")
    n = n / nn[:, None]
    area, _ = area_and_polar_moment(v - c)
    if area <= 0.0:
        raise ValueError("vertices must be counter-clockwise (positive area)")
    if mu is not None and not (mu >= 0.0 and math.isfinite(mu)):
        raise ValueError("mu must be None or a finite number >= 0")
    s = settings
    for name in ("force", "torque", "stiffness", "damping"):
        if not getattr(s, name) >= 0.0:
            raise ValueError(f"settings.{name} must be >= 0")
    for name in ("phase_s", "stiffness", "mass", "step", "output_period"):
        if not getattr(s, name) > 0.0:
            raise ValueError(f"settings.{name} must be > 0")
    if s.directions < 1:
        raise ValueError("settings.directions must be >= 1")
    if s.inertia is not None and not s.inertia > 0.0:
        raise ValueError("settings.inertia must be > 0")
    if s.preload is not None and not s.preload >= 0.0:
        raise ValueError("settings.preload must be >= 0")
    return v - c, p - c, n, area


# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Plan:
    """Everything the Exudyn model is built from, in the object frame about the centroid."""

    vertices: np.ndarray  # (n, 2)
    points: np.ndarray  # (k, 2) contacts
    normals: np.ndarray  # (k, 2) inward unit normals
    finger_radius: float
    centres: np.ndarray  # (k, 2) finger sphere centres, pushed in by the squeeze
    mass: float
    inertia: float
    mu: float
    v_reg: float  # friction regularisation velocity, m/s
    h: float  # integration step, s
    n_steps: int
    t_end: float


def verify_grasp(
    vertices: np.ndarray,
    centroid: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    mu: float | None,
    settings: VerifySettings = VerifySettings(),
) -> VerifyResult:
    """Simulate the grasp under the disturbance sequence; see the module docstring.

    ``vertices`` (n, 2) counter-clockwise in the object frame, ``centroid`` (2,) its centre of
    gravity, ``points`` (k, 2) finger contact points on the boundary, ``normals`` (k, 2) inward
    unit normals (the direction in which each finger can push), ``mu`` the friction coefficient
    or None for frictionless fingers.
    """
    plan = _plan(vertices, centroid, points, normals, mu, settings)
    ok, qd, vd = _solve(plan, settings)
    return _measure(plan, settings, ok, qd, vd)


def _plan(vertices, centroid, points, normals, mu, s: VerifySettings) -> _Plan:
    """Check the input and work out the fingers, mass, squeeze and integration step."""
    v, p, n, area = _validate(vertices, centroid, points, normals, mu, s)
    k_f = len(p)
    mu_eff = 0.0 if mu is None else float(mu)
    radius_obj = float(np.max(np.linalg.norm(v, axis=1)))
    r_f = _finger_radius(v, p, n, radius_obj, s)

    mass = float(s.mass)
    if s.inertia is None:
        _, j_area = area_and_polar_moment(v)
        inertia = mass * j_area / area
    else:
        inertia = float(s.inertia)

    # preload: penetrations in equilibrium, largest force = preload
    preload = max(s.force, s.torque / radius_obj) if s.preload is None else s.preload
    w = (
        _balanced_preload(p, n, radius_obj, mu_eff, s.preload_cone)
        if preload > 0.0
        else np.zeros(k_f)
    )
    delta = w * preload / s.stiffness
    f_pre = s.stiffness * delta

    # step size and friction regularisation from RK44 stability estimates
    # (estimates of the largest eigenvalues; the mobility of a contact point is at most
    # 1/m + rho^2/I, the stiffness acts on one mode at most k_f*k)
    rho = np.linalg.norm(p, axis=1)
    inv_m_eff = 1.0 / mass + float(np.max(rho)) ** 2 / inertia
    omega2 = k_f * s.stiffness * inv_m_eff
    lam_damp = k_f * s.damping * inv_m_eff + 1.0 / GROUND_DAMPING_TIME
    h_max = min(RK_OMEGA_LIMIT / math.sqrt(omega2), RK_REAL_LIMIT / lam_damp)
    v_reg = MIN_FRICTION_ZONE
    if mu_eff > 0.0:
        # sticking friction is a viscous term mu*f_n/v_reg per contact; the sum of the normal
        # forces is about the squeeze plus what the disturbance adds
        rho_min = max(float(np.min(rho)), 0.2 * radius_obj)
        fn_sum = float(np.sum(f_pre)) + s.force + s.torque / rho_min
        inv_m_fric = max(1.0 / mass, float(np.max(rho)) ** 2 / inertia)
        lam_fric_per_v = mu_eff * fn_sum * inv_m_fric  # times 1/v_reg
        h_fric = RK_REAL_LIMIT * v_reg / lam_fric_per_v
        if h_fric < min(s.step, h_max):
            # enlarge the zone rather than shrink the step below a fraction of the requested one
            h_target = max(h_fric, MIN_STEP_FRACTION * min(s.step, h_max))
            v_reg = max(v_reg, lam_fric_per_v * h_target / RK_REAL_LIMIT)
            h_max = min(h_max, h_target)
    t_end = (s.directions + 2) * s.phase_s
    h = min(s.step, h_max)
    # a whole number of steps per output period keeps the samples evenly spaced
    per_output = max(1, math.ceil(s.output_period / h - 1e-9))
    n_outputs = max(1, round(t_end / s.output_period))
    n_steps = per_output * n_outputs
    return _Plan(
        vertices=v,
        points=p,
        normals=n,
        finger_radius=r_f,
        centres=p - n * (r_f - delta)[:, None],
        mass=mass,
        inertia=inertia,
        mu=mu_eff,
        v_reg=v_reg,
        h=t_end / n_steps,
        n_steps=n_steps,
        t_end=t_end,
    )


def _finger_radius(v, p, n, radius_obj: float, s: VerifySettings) -> float:
    """Each point must be on the boundary, and a finger sphere outside the object must touch
    the boundary exactly there along the normal; in a concave notch the sphere is made
    smaller."""
    tol = 1e-5 * radius_obj
    _, d_p, _ = _closest_on_edges(p, v, np.roll(v, -1, axis=0))
    off = np.min(d_p, axis=1) > tol
    if np.any(off):
        raise ValueError(f"fingers {np.flatnonzero(off).tolist()}: point not on the boundary")
    r_f = s.finger_radius or FINGER_RADIUS_FRACTION * radius_obj
    while True:
        bad = _bad_normals(p, n, v, r_f, tol)
        if not np.any(bad) or r_f < MIN_FINGER_RADIUS_FRACTION * radius_obj:
            break
        r_f *= 0.5
    if np.any(bad):
        raise ValueError(
            f"fingers {np.flatnonzero(bad).tolist()}: the normal must point into the object "
            "(a finger outside must be able to touch the point along it)"
        )
    return r_f


def _solve(plan: _Plan, s: VerifySettings) -> tuple[bool, np.ndarray, np.ndarray]:
    """Build the Exudyn model of the plan and integrate it: (solver ok, stored coordinates
    (T, 1 + 3) and velocities (T, 1 + 3) with time in column 0)."""
    import exudyn as exu  # here, not at module level: only verification needs Exudyn
    import exudyn.itemInterface as eii

    h, n_steps = plan.h, plan.n_steps
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround())
    node = mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
    mbs.AddObject(eii.ObjectRigidBody2D(nodeNumber=node, mass=plan.mass, inertia=plan.inertia))
    m_body = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=node))

    # light viscous damping to ground on x, y, theta
    g_node = mbs.AddNode(eii.NodePointGround())
    m_g = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=g_node, coordinate=0))
    for i, c_i in enumerate((plan.mass, plan.mass, plan.inertia)):
        m_c = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=i))
        mbs.AddObject(
            eii.CoordinateSpringDamper(
                markerNumbers=[m_g, m_c], stiffness=0.0, damping=c_i / GROUND_DAMPING_TIME
            )
        )

    r_f = plan.finger_radius
    radius_obj = float(np.max(np.linalg.norm(plan.vertices, axis=1)))
    h_z = 4.0 * r_f
    gc = mbs.AddGeneralContact()
    gc.verboseMode = 0
    gc.SetFrictionPairings(np.array([[plan.mu]]))
    gc.frictionProportionalZone = plan.v_reg
    box = 3.0 * radius_obj + 2.0 * r_f
    gc.SetSearchTreeBox(pMin=[-box, -box, -2.0 * h_z], pMax=[box, box, 2.0 * h_z])
    gc.SetSearchTreeCellSize(numberOfCells=[4, 4, 1])
    k_side, d_side = 2.0 * s.stiffness, 0.5 * s.damping  # series stiffness, parallel damping
    add_polygon_walls(gc, m_body, plan.vertices, h_z, k_side, d_side)
    for c_i in plan.centres:
        # a rigid (not position) marker: GeneralContact needs the orientation for friction
        m_f = mbs.AddMarker(
            eii.MarkerBodyRigid(bodyNumber=ground, localPosition=[c_i[0], c_i[1], 0.0])
        )
        gc.AddSphereWithMarker(
            m_f, radius=r_f, contactStiffness=k_side, contactDamping=d_side, frictionMaterialIndex=0
        )

    m_pos = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=node))
    l_force = mbs.AddLoad(eii.LoadForceVector(markerNumber=m_pos, loadVector=[0.0, 0.0, 0.0]))
    l_torque = mbs.AddLoad(eii.LoadTorqueVector(markerNumber=m_body, loadVector=[0.0, 0.0, 0.0]))

    # the prescribed load, evaluated at the middle of each step (zero-order hold per step);
    # Exudyn calls the pre-step function with the END time of the coming step (checked, 1.13.6)
    t_mid = (np.arange(n_steps + 1) - 0.5) * h
    w_steps = _wrench_profile(t_mid, s).tolist()

    def pre_step(mbs_, t):
        i = min(max(round(t / h), 1), n_steps)
        wi = w_steps[i]
        mbs_.SetLoadParameter(l_force, "loadVector", [wi[0], wi[1], 0.0])
        mbs_.SetLoadParameter(l_torque, "loadVector", [0.0, 0.0, wi[2]])
        return True

    s_q = mbs.AddSensor(
        eii.SensorNode(
            nodeNumber=node,
            storeInternal=True,
            outputVariableType=exu.OutputVariableType.Coordinates,
        )
    )
    s_v = mbs.AddSensor(
        eii.SensorNode(
            nodeNumber=node,
            storeInternal=True,
            outputVariableType=exu.OutputVariableType.Coordinates_t,
        )
    )
    mbs.Assemble()

    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = s.output_period
    ss.timeIntegration.numberOfSteps = n_steps
    ss.timeIntegration.endTime = plan.t_end
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.explicit.computeEndOfStepAccelerations = False
    ss.show.computationTime = False
    ss.parallel.numberOfThreads = 1
    # Ctrl-C stops the solver cleanly and is raised here (sim.core.exudyn_solve)
    ok = solve_dynamic(mbs, ss, exu.DynamicSolverType.RK44, pre_step)
    return (
        bool(ok),
        np.asarray(mbs.GetSensorStoredData(s_q)),
        np.asarray(mbs.GetSensorStoredData(s_v)),
    )


def _measure(
    plan: _Plan, s: VerifySettings, ok: bool, qd: np.ndarray, vd: np.ndarray
) -> VerifyResult:
    """The object's largest displacement and rotation, the finger forces, the verdict."""
    t = qd[:, 0].copy()
    pose = qd[:, 1:4].copy()
    vel = vd[:, 1:4].copy()
    wrench = _wrench_profile(t, s)
    forces = _finger_forces(
        pose,
        vel,
        plan.vertices,
        plan.centres,
        plan.finger_radius,
        s.stiffness,
        s.damping,
        plan.mu,
        plan.v_reg,
    )
    finite = ok and bool(np.all(np.isfinite(pose))) and bool(np.all(np.isfinite(forces)))
    if finite:
        max_disp = float(np.max(np.linalg.norm(pose[:, :2], axis=1)))
        max_rot = float(np.max(np.abs(pose[:, 2])))
    else:
        max_disp = max_rot = math.inf
    passed = finite and max_disp <= s.disp_tol and max_rot <= s.rot_tol
    return VerifyResult(
        t=t,
        pose=pose,
        contact_forces=forces,
        wrench=wrench,
        max_displacement=max_disp,
        max_rotation=max_rot,
        passed=bool(passed),
    )


def _finger_forces(pose, vel, v, centres, r_f, k, d, mu, v_reg) -> np.ndarray:
    """Force on the object from each finger (T, k, 2), world frame, with Exudyn's contact law.

    Per polygon edge (= one wall of the prism) a finger sphere closer than its radius, on the
    outer side of the edge, gives ``f = k*gap + d*gap_rate`` along the line from the sphere centre
    to the closest point, halved when the closest point is an edge end (a vertex is always found
    on two walls), plus regularised friction ``mu*(-f)*v_t/max(|v_t|, v_reg)`` (Exudyn:
    ``GeneralContact::ComputeContactTrigsRigidBodyBased``, ``ContactHelper::ComputeFrictionForce``).
    """
    n_t = len(pose)
    c, s_ = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    rot = np.stack([np.stack([c, -s_], -1), np.stack([s_, c], -1)], -2)  # (T, 2, 2)
    pos = pose[:, None, :2]  # (T, 1, 2)
    # finger centres in the object frame
    rel = centres[None, :, :] - pos  # (T, k, 2)
    loc = np.einsum("tji,tkj->tki", rot, rel)  # R^T rel
    a, b = v, np.roll(v, -1, axis=0)
    q_loc, dist, interior = _closest_on_edges(loc, a, b)  # (T, k, E, 2), (T, k, E)
    edge = b - a
    out_n = np.stack([edge[:, 1], -edge[:, 0]], -1)  # outward (CCW polygon), (E, 2)
    outside = np.sum((loc[:, :, None, :] - q_loc) * out_n, axis=-1) > 0.0
    active = (dist < r_f) & outside & (dist > 0.0)
    # world quantities
    q_w = np.einsum("tij,tkej->tkei", rot, q_loc) + pos[:, :, None, :]  # (T, k, E, 2)
    dp = q_w - centres[None, :, None, :]  # from sphere to object
    safe = np.where(active, dist, 1.0)
    n0 = dp / safe[..., None]
    omega = vel[:, 2][:, None, None]
    arm = q_w - pos[:, :, None, :]
    v_obj = vel[:, None, None, :2] + omega[..., None] * np.stack([-arm[..., 1], arm[..., 0]], -1)
    vn = np.sum(n0 * v_obj, axis=-1)
    f_n = k * (dist - r_f) + d * vn  # negative = pressure, as in Exudyn
    f_n = np.where(interior, f_n, 0.5 * f_n)
    f_vec = f_n[..., None] * n0  # Exudyn's fVec (acting on the sphere side)
    if mu > 0.0:
        vt = v_obj - vn[..., None] * n0
        vt_norm = np.linalg.norm(vt, axis=-1)
        scale = mu * (-f_n) / np.maximum(vt_norm, v_reg)
        f_vec = f_vec + scale[..., None] * vt
    f_obj = -np.where(active[..., None], f_vec, 0.0)  # reaction on the object
    out = np.sum(f_obj, axis=2)
    assert out.shape == (n_t, len(centres), 2)
    return out
