"""The walk measured at every integration step (`sim.kinds.biped.energy`): work against
closed forms (a chattering velocity that a sampler at an even stride misreads), the PD torque
in force in each step, GeneralContact's law by hand, and real walks: the default settings
close the energy account and do not chatter; the old friction zone chatters and fails."""

from __future__ import annotations

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped import energy as we
from sim.kinds.biped.exudyn_model import Ground, walk
from tools.biped_optimise import optimise_step

pytestmark = pytest.mark.xdist_group("test_walk_energy")  # one worker: module fixtures once

TINY = ["seed=2", "ga.population=24", "ga.generations=15", "refine.max_iter=60"]


def _trace(t: np.ndarray, qd: np.ndarray) -> we.Trace:
    n = len(t)
    u = np.zeros((n, 6 + qd.shape[1]))
    ud = np.zeros_like(u)
    ud[:, 6:] = qd
    u[:, 6:] = np.concatenate([np.zeros((1, qd.shape[1])), np.cumsum(qd[:-1], 0) * (t[1] - t[0])])
    zeros = np.zeros((n, 8, 3))
    return we.Trace(t=t, u=u, ud=ud, sphere_p=zeros, sphere_v=zeros)


def test_work_is_summed_over_every_step_not_sampled():
    """A velocity alternating +a / -b at every step under a constant torque does work
    |tau| (a + b) / 2 per second; every 50th sample sees only +a."""
    h, n, a, b, tau = 1e-4, 10_001, 0.85, 0.66, 3.0
    t = np.arange(n) * h
    qd = np.where(np.arange(n) % 2 == 0, a, -b)[:, None]
    work = we.joint_work(_trace(t, qd), qd, np.full((n, 1), tau))
    expected = tau * (a + b) / 2 * (t[-1] - t[0])
    assert work[0] == pytest.approx(expected, rel=1e-3)
    assert we.chatter(qd)[0] > 0.99


def test_a_smooth_velocity_does_not_count_as_chatter():
    t = np.arange(20_000) * 1e-4
    qd = np.column_stack([np.sin(2 * np.pi * t), 0.3 * np.cos(5 * t) + 0.01 * t])
    assert we.chatter(qd).max() < 0.01


def test_the_torque_in_each_step_is_the_pd_of_its_control_step():
    """Feed-forward plus stiffness x (target - q) plus damping x (rate - qd), with the
    action of control step k in force from k * dt on (not from the next sample)."""
    h, dt = 1e-3, 0.005
    t = np.arange(12) * h
    rng = np.random.default_rng(3)
    qd = rng.normal(size=(12, 2))
    trace = _trace(t, qd)
    signs = np.array([1.0, -1.0])
    trace.u[:, 6:] *= signs
    trace.ud[:, 6:] *= signs
    actions = [
        (np.array([0.1, 0.2]), np.array([0.0, 1.0]), np.array([5.0, -2.0])),
        (np.array([0.3, -0.1]), np.array([1.0, 0.0]), np.array([-1.0, 4.0])),
        (np.array([0.0, 0.0]), np.array([0.0, 0.0]), np.array([0.0, 0.0])),
    ]
    K, D = np.array([100.0, 50.0]), np.array([2.0, 1.0])
    q, qd_out, tau = we.joint_torques(trace, actions, signs, K, D, dt, 6)
    np.testing.assert_allclose(qd_out, qd)
    for i, ti in enumerate(t):
        k = min(round(ti * 1e3) // 5, 2)
        target, rate, ff = actions[k]
        np.testing.assert_allclose(tau[i], ff + K * (target - q[i]) + D * (rate - qd[i]))


def test_contact_forces_follow_generalcontacts_law_by_hand():
    """A sphere 1 mm into flat ground, sinking at 0.1 m/s: normal k d + c v; sliding at
    0.5 m/s (above the zone) friction mu N against the slip; at 0.02 m/s (inside a 0.1 m/s
    zone) a fifth of that."""
    ground = Ground(np.zeros((3, 3)), np.zeros((1, 3), int), "flat")
    r, k, c, mu, zone = 0.01, 1e5, 150.0, 0.8, 0.1
    p = np.zeros((1, 8, 3))
    p[0, :, 2] = 1.0  # far above the ground
    p[0, 0] = [0.0, 0.0, r - 1e-3]
    p[0, 1] = [0.3, 0.0, r - 1e-3]
    v = np.zeros((1, 8, 3))
    v[0, 0] = [0.5, 0.0, -0.1]
    v[0, 1] = [0.0, 0.02, -0.1]
    trace = we.Trace(
        t=np.zeros(1), u=np.zeros((1, 20)), ud=np.zeros((1, 20)), sphere_p=p, sphere_v=v
    )
    f = we.contact_forces(trace, ground, r, k, c, mu, zone)
    normal = k * 1e-3 + c * 0.1
    np.testing.assert_allclose(f[0, 0], [-mu * normal, 0.0, normal])
    np.testing.assert_allclose(f[0, 1], [0.0, -mu * normal * 0.02 / zone, normal])
    np.testing.assert_allclose(f[0, 2:], 0.0)


@pytest.fixture(scope="module")
def gait():
    config = parse_scenario("name: t\nkind: biped\n", overrides=[*TINY, "verify.steps=2"])
    return config, optimise_step(config).P


@pytest.mark.slow
def test_the_default_walk_closes_its_energy_account_and_does_not_chatter(gait):
    """Kinetic energy's change (Exudyn's mass matrix) equals the work of motors, gravity and
    contacts within 5 %, no joint flips at the step rate, and the walk passes."""
    config, P = gait
    s = walk(config, P).summary
    assert not s["fell"]
    assert s["chatter_share"] < we.CHATTER_SHARE
    assert s["energy"]["residual_share"] < we.ENERGY_TOLERANCE
    assert s["energy"]["contact"] < 0  # the ground takes energy out
    assert we.doubts(s) == []
    assert s["work_per_step"] == pytest.approx(sum(s["work_per_step_by_joint"].values()))
    assert s["integration_steps"] == pytest.approx(s["sim_time"] / config.verify.step_size, abs=2)


@pytest.mark.slow
def test_a_stiff_friction_zone_chatters_and_the_check_says_so(gait):
    """The old 0.01 m/s zone made the stance foot chatter at every Euler step: the walk's
    own figures say so, and the check fails on them."""
    _, P = gait
    stiff = parse_scenario(
        "name: t\nkind: biped\n", overrides=[*TINY, "verify.steps=2", "verify.friction_zone=0.01"]
    )
    s = walk(stiff, P).summary
    assert s["chatter_share"] > we.CHATTER_SHARE
    assert s["energy"]["residual_share"] > we.ENERGY_TOLERANCE
    why = we.doubts(s)
    assert any("chatters" in w for w in why) and any("energy account" in w for w in why)


@pytest.mark.slow
def test_a_push_is_survived_or_not_and_said(gait):
    """A lateral push on the pelvis (verify.push): a small one is survived, a hard one fells
    the robot after it lands, a late one is never applied; the energy account includes it."""
    _, P = gait
    base = [*TINY, "verify.steps=3"]

    def pushed(force: float, at: float) -> dict:
        sets = [*base, f"verify.push={{force: {force}, at: {at}}}"]
        return walk(parse_scenario("name: t\nkind: biped\n", overrides=sets), P).summary

    soft, hard, late = pushed(20, 0.6), pushed(400, 0.6), pushed(400, 50.0)
    assert soft["push"]["applied"] and soft["push"]["survived"] and not soft["fell"]
    assert soft["energy"]["external"] != 0.0
    assert soft["energy"]["residual_share"] < we.ENERGY_TOLERANCE
    assert hard["push"]["applied"] and hard["push"]["survived"] is False
    assert hard["fell"] and hard["fall_time"] > 0.6 and hard["steps_walked"] < 3
    assert late["push"] == late["push"] | {"applied": False, "survived": None}
    assert not late["fell"] and late["steps_walked"] == 3
    assert late["energy"]["external"] == 0.0


def _falling_point(mass: float, t: np.ndarray):
    """An Exudyn mass point and the trace of its free fall from rest (closed form)."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    node = mbs.AddNode(eii.NodePoint(referenceCoordinates=[0.0, 0.0, 0.0]))
    mbs.AddObject(eii.MassPoint(nodeNumber=node, mass=mass))
    mbs.Assemble()
    g = 9.81
    u = np.zeros((len(t), 3))
    ud = np.zeros((len(t), 3))
    u[:, 2], ud[:, 2] = -0.5 * g * t**2, -g * t
    zeros = np.zeros((len(t), 8, 3))
    return sc, mbs, we.Trace(t=t, u=u, ud=ud, sphere_p=zeros, sphere_v=zeros)


def test_the_energy_account_closes_on_a_free_fall_and_sees_what_is_missing():
    """Kinetic energy from Exudyn's mass matrix, 1/2 m (g t)^2, equals gravity's work
    m g (g t^2 / 2): residual 0; energy put in by nobody (an external push left out of the
    account) is the residual, as a share of the motors' work."""
    m, t = 2.0, np.linspace(0.0, 0.5, 51)
    _sc, mbs, trace = _falling_point(m, t)
    none = np.zeros((len(t), 1))
    z = (float(trace.u[0, 2]), float(trace.u[-1, 2]))
    forces = np.zeros((len(t), 8, 3))
    closed = we.energy_account(mbs, trace, none, none, forces, z, m, 9.81)
    fall = 0.5 * m * (9.81 * 0.5) ** 2
    assert closed["kinetic_change"] == pytest.approx(fall)
    assert closed["gravity"] == pytest.approx(fall)
    assert abs(closed["residual"]) < 1e-9 and closed["motor"] == 0.0
    pushed = we.energy_account(mbs, trace, none, none, forces, z, m, 9.81, external=3.0)
    assert pushed["residual"] == pytest.approx(-3.0)
    tau, qd = np.full((len(t), 1), 2.0), np.full((len(t), 1), 1.5)  # 3 W for 0.5 s
    working = we.energy_account(mbs, trace, qd, tau, forces, z, m, 9.81)
    assert working["motor"] == pytest.approx(1.5) and working["motor_abs"] == pytest.approx(1.5)
    assert working["residual"] == pytest.approx(-1.5)
    assert working["residual_share"] == pytest.approx(1.0)


def test_contact_work_is_force_times_sphere_velocity():
    """A sphere pushed up by a constant 10 N while it rises at 0.2 m/s for 1 s: +2 J."""
    m, t = 1.0, np.linspace(0.0, 1.0, 101)
    _sc, mbs, trace = _falling_point(m, t)
    trace.u[:] = 0.0
    trace.ud[:] = 0.0
    trace.sphere_v = np.zeros((len(t), 8, 3))
    trace.sphere_v[:, 3, 2] = 0.2
    forces = np.zeros((len(t), 8, 3))
    forces[:, 3, 2] = 10.0
    none = np.zeros((len(t), 1))
    account = we.energy_account(mbs, trace, none, none, forces, (0.0, 0.0), m, 9.81)
    assert account["contact"] == pytest.approx(2.0)


def test_foot_slip_is_the_speed_of_loaded_spheres_only():
    t = np.arange(3) * 0.01
    v = np.zeros((3, 8, 3))
    v[:, 0] = [0.03, 0.04, 0.0]  # loaded, sliding 5 cm/s
    v[:, 1] = [0.0, 0.0, 0.0]  # loaded, still
    v[:, 4] = [1.0, 0.0, 0.0]  # the swing foot flying: not slip
    f = np.zeros((3, 8, 3))
    f[:, 0, 2] = f[:, 1, 2] = 100.0
    f[:, 2, 2] = 5.0  # under a quarter of its foot's load: not counted
    trace = we.Trace(t=t, u=np.zeros((3, 20)), ud=np.zeros((3, 20)), sphere_p=v * 0, sphere_v=v)
    assert we.foot_slip(trace, f) == pytest.approx(0.025)
    assert we.foot_slip(trace, np.zeros_like(f)) == 0.0


def test_doubts_and_rows_say_what_fails_in_numbers():
    ok = {
        "chatter_share": 0.1,
        "chatter_joint": "l_knee",
        "energy": {"residual": 0.5, "residual_share": 0.01, "motor_abs": 50.0},
        "work_per_step": 8.0,
        "planned_work_per_step": 7.5,
    }
    assert we.doubts(ok) == []
    assert we.doubts({}) == []
    bad = ok | {"chatter_share": 0.97, "chatter_joint": "r_ankle_roll"}
    bad["energy"] = {"residual": 27.0, "residual_share": 0.55, "motor_abs": 49.0}
    why = we.doubts(bad)
    assert "r_ankle_roll (97% of steps" in why[0]
    assert "+27 J off (55% of the motors' work)" in why[1]
    edge = ok | {"chatter_share": we.CHATTER_SHARE}
    edge["energy"] = {"residual": 1.0, "residual_share": we.ENERGY_TOLERANCE, "motor_abs": 20}
    assert we.doubts(edge) == []
    rows = dict((r[0], r[1]) for r in we.summary_rows(ok))
    assert rows["work walked"] == "8 J per step, 1.07x the plan (7.5)"
    assert rows["energy account"] == "+0.5 J unexplained (1.0% of 50 J motor work)"
    pushed = ok | {
        "push": {"force": 60.0, "at": 1.0, "duration": 0.1, "applied": True, "survived": False},
        "cop_vs_zmp_single_support_mean": 0.0081,
        "cop_vs_zmp_single_support_max": 0.0214,
    }
    rows = dict((r[0], r[1]) for r in we.summary_rows(pushed))
    assert rows["push"].text == "60 N at 1 s for 0.1 s: FELL" and rows["push"].alarm
    assert rows["CoP vs ZMP, 1 foot"] == "8.1 mm mean, 21 mm max"
    late = pushed | {"push": pushed["push"] | {"applied": False, "survived": None}}
    assert dict((r[0], r[1]) for r in we.summary_rows(late))["push"].endswith("not reached")


def _two_link():
    """A planar two-link arm (unit masses 0.5 m along unit links) as an Exudyn tree."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    node = mbs.AddNode(
        eii.NodeGenericODE2(
            referenceCoordinates=[0.0, 0.0],
            initialCoordinates=[0.0, 0.0],
            initialCoordinates_t=[0.0, 0.0],
            numberOfODE2Coordinates=2,
        )
    )
    mbs.AddObject(
        eii.ObjectKinematicTree(
            nodeNumber=node,
            jointTypes=[exu.JointType.RevoluteZ] * 2,
            linkParents=[-1, 0],
            jointTransformations=exu.Matrix3DList([np.eye(3)] * 2),
            jointOffsets=exu.Vector3DList([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]),
            linkInertiasCOM=exu.Matrix3DList([np.zeros((3, 3))] * 2),
            linkCOMs=exu.Vector3DList([[0.5, 0.0, 0.0]] * 2),
            linkMasses=[1.0, 1.0],
            gravity=[0.0, 0.0, 0.0],
        )
    )
    mbs.Assemble()
    return sc, mbs


def _two_link_energy(q: np.ndarray, qd: np.ndarray) -> float:
    """1/2 sum m v^2 of the two point masses, by hand."""
    a, b = q
    da, db = qd
    v1 = 0.5 * da
    vx = -np.sin(a) * da - 0.5 * np.sin(a + b) * (da + db)
    vy = np.cos(a) * da + 0.5 * np.cos(a + b) * (da + db)
    return 0.5 * (v1**2 + vx**2 + vy**2)


def test_kinetic_energy_is_that_of_the_moving_masses():
    """Exudyn's mass matrix of a two-link tree gives the point masses' kinetic energy at
    several configurations (the elbow changes the inertia)."""
    _sc, mbs = _two_link()
    rng = np.random.default_rng(11)
    for _ in range(4):
        q, qd = rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2)
        assert we.kinetic_energy(mbs, q, qd) == pytest.approx(_two_link_energy(q, qd))


def test_the_account_uses_the_first_and_last_states_and_every_steps_power():
    """Start and end in other configurations and speeds, torques and rates that change every
    step, gravity between two heights: every term as by hand, residual what is left."""
    _sc, mbs = _two_link()
    n = 6
    t = np.arange(n) * 0.1
    u = np.column_stack([np.linspace(0.2, 1.2, n), np.linspace(-1.0, 0.7, n)])
    ud = np.column_stack([np.linspace(1.0, -2.0, n), np.linspace(0.5, 3.0, n)])
    tau = np.column_stack([np.arange(n) + 1.0, -2.0 * np.arange(n)])
    v = np.zeros((n, 8, 3))
    v[:, 2, 2] = np.arange(n) * 0.1
    f = np.zeros((n, 8, 3))
    f[:, 2, 2] = 10.0 + np.arange(n)
    trace = we.Trace(t=t, u=u, ud=ud, sphere_p=np.zeros((n, 8, 3)), sphere_v=v)
    got = we.energy_account(mbs, trace, ud, tau, f, (0.3, 0.1), 2.0, 9.81, external=0.7)
    motor = sum(float(tau[i] @ ud[i]) * 0.1 for i in range(n - 1))
    motor_abs = sum(float(np.abs(tau[i] * ud[i]).sum()) * 0.1 for i in range(n - 1))
    contact = sum(float(f[i, 2, 2] * v[i, 2, 2]) * 0.1 for i in range(n - 1))
    kinetic = _two_link_energy(u[-1], ud[-1]) - _two_link_energy(u[0], ud[0])
    grav = 2.0 * 9.81 * 0.2
    assert got["motor"] == pytest.approx(motor)
    assert got["motor_abs"] == pytest.approx(motor_abs)
    assert got["contact"] == pytest.approx(contact)
    assert got["gravity"] == pytest.approx(grav)
    assert got["external"] == 0.7
    assert got["kinetic_change"] == pytest.approx(kinetic)
    residual = kinetic - (motor + grav + contact + 0.7)
    assert got["residual"] == pytest.approx(residual)
    assert got["residual_share"] == pytest.approx(abs(residual) / motor_abs)


def test_chatter_counts_sign_flips_among_moving_increments_per_joint():
    """Per joint: flips / increments that moved; a joint at rest is not chattering, a stop
    (increment 0) is not a flip, too short a record says nothing."""
    qd = np.zeros((7, 3))
    qd[:, 0] = [0, 1, 0, 1, 0, 1, 0]  # flips every step: 5 of 5
    qd[:, 1] = [0, 1, 2, 2, 2, 3, 2]  # d = 1 1 0 0 1 -1: one flip among 4 moving pairs
    np.testing.assert_allclose(we.chatter(qd), [1.0, 0.25, 0.0])
    assert we.chatter(qd[:3]).tolist() == [0.0, 0.0, 0.0]
    four = np.array([[0.0], [1.0], [0.0], [1.0]])
    assert we.chatter(four)[0] == 1.0


def test_the_sensors_keep_every_step_and_sphere_velocities_are_step_displacements():
    """A falling point integrated 40 explicit steps with the sensors of `add_sensors`: one
    row per step from t = 0, the last equal to the node's state at the end; spheres from the
    given kinematics, their velocities each step's displacement over its length."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    node = mbs.AddNode(
        eii.NodePoint(referenceCoordinates=[0.0, 0.0, 0.0], initialVelocities=[0.5, 0.0, 2.0])
    )
    mbs.AddObject(eii.MassPoint(nodeNumber=node, mass=1.0))
    marker = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=node))
    mbs.AddLoad(eii.LoadForceVector(markerNumber=marker, loadVector=[0.0, 0.0, -9.81]))
    sensors = we.add_sensors(mbs, node)
    mbs.Assemble()
    h, n = 1e-3, 40
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 0.5 * h
    ss.timeIntegration.numberOfSteps = n
    ss.timeIntegration.endTime = n * h
    ss.timeIntegration.verboseMode = 0
    mbs.SolveDynamic(ss, solverType=exu.DynamicSolverType.ExplicitEuler)

    def spheres(u: np.ndarray) -> np.ndarray:
        return np.repeat(u[:, None, :] * np.array([1.0, 2.0, 3.0]), 8, axis=1)

    trace = we.read_trace(mbs, sensors, spheres)
    np.testing.assert_allclose(trace.t, np.arange(n + 1) * h, atol=1e-12)
    end = mbs.GetNodeOutput(node, exu.OutputVariableType.Coordinates)
    np.testing.assert_allclose(trace.u[-1], end)
    np.testing.assert_allclose(trace.ud[0], [0.5, 0.0, 2.0])
    np.testing.assert_allclose(trace.sphere_p[:, 5], trace.u * [1.0, 2.0, 3.0])
    step = np.diff(trace.sphere_p, axis=0) / h
    np.testing.assert_allclose(trace.sphere_v[:-1], step, atol=1e-9)
    np.testing.assert_allclose(trace.sphere_v[-1], step[-1], atol=1e-9)
    assert trace.sphere_v.shape == (n + 1, 8, 3)
