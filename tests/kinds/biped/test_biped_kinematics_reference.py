"""The biped tree, its kinematics, leg IK and Newton-Euler against independent references:
hand-worked poses and masses, finite differences of the forward kinematics, FK(IK(target))
at random turned and tilted targets, and Exudyn's own KinematicTree (mass matrix and
right-hand side) for the same tree at random floating, turning states."""

from __future__ import annotations

import math

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import gait
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.model import (
    JOINTS,
    LEFT,
    LEFT_FOOT_LINK,
    LIMIT_NAMES,
    N_JOINTS,
    RIGHT,
    RIGHT_FOOT_LINK,
    TORSO_LINK,
    box_inertia,
    build_model,
)

A, B, H, W2, WAIST, TORSO = 0.30, 0.30, 0.05, 0.08, 0.08, 0.40  # the default robot's lengths


@pytest.fixture(scope="module")
def config():
    return parse_scenario("name: t\nkind: biped\n")


@pytest.fixture
def model(config):
    """Built anew for each test, so that mutation testing sees every test reach build_model."""
    return build_model(config)


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _mat(m: np.ndarray) -> sp.Mat:
    return tuple(tuple(float(x) for x in row) for row in m)  # type: ignore[return-value]


def _fk(model, q, p0=(0.0, 0.0, 0.0), r0=None):
    """Forward kinematics on floats: positions (15, 3), rotations (15, 3, 3), axes (15, 3)."""
    r0 = np.eye(3) if r0 is None else r0
    kin = dy.forward_kinematics(sp.NP, model, tuple(p0), _mat(r0), [float(x) for x in q])
    p = np.array([np.asarray(v, float) for v in kin.p])
    R = np.array([np.asarray(m, float) for m in kin.R])
    z = np.array([np.asarray(v, float) for v in kin.z])
    return p, R, z


def _vee(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


# -- the tree description ------------------------------------------------------------------------


def test_tree_layout_hand_worked(model) -> None:
    """Parents, axes, signs and offsets of the 14 joints as the model's docstring lays them
    out (right yaw and roll mirrored), and the index constants."""
    parents = [link.parent for link in model.links]
    assert parents == [-1, 0, 1, 2, 3, 4, 5, 0, 7, 8, 9, 10, 11, 0, 13]
    assert [link.axis for link in model.links[1:]] == [2, 0, 1, 1, 1, 0] * 2 + [1, 0]
    signs = [link.sign for link in model.links[1:]]
    assert signs == [1, 1, 1, 1, 1, 1, -1, -1, 1, 1, 1, -1, 1, 1]
    offsets = [link.offset for link in model.links]
    assert offsets[1] == pytest.approx((0, W2, 0)) and offsets[7] == pytest.approx((0, -W2, 0))
    assert offsets[4] == pytest.approx((0, 0, -A)) and offsets[10] == pytest.approx((0, 0, -A))
    assert offsets[5] == pytest.approx((0, 0, -B)) and offsets[11] == pytest.approx((0, 0, -B))
    assert offsets[13] == pytest.approx((0, 0, WAIST))
    for i in (0, 2, 3, 6, 8, 9, 12, 14):
        assert offsets[i] == (0.0, 0.0, 0.0), i
    legs = ("hip_yaw", "hip_roll", "thigh", "shank", "ankle_pitch", "foot")
    names = ["pelvis", *(f"l_{n}" for n in legs), *(f"r_{n}" for n in legs), "torso_pitch"]
    assert [link.name for link in model.links] == [*names, "torso"]  # the records' keys
    assert model.links[0].name == "pelvis" and model.links[TORSO_LINK].name == "torso"
    assert model.links[LEFT_FOOT_LINK].name == "l_foot"
    assert model.links[RIGHT_FOOT_LINK].name == "r_foot"
    assert (
        len(JOINTS) == N_JOINTS == 14 and tuple(range(6)) == LEFT and tuple(range(6, 12)) == RIGHT
    )
    assert model.chain(LEFT_FOOT_LINK) == [0, 1, 2, 3, 4, 5]
    assert model.chain(RIGHT_FOOT_LINK) == [6, 7, 8, 9, 10, 11]
    assert model.chain(TORSO_LINK) == [12, 13]
    assert model.chain(4) == [0, 1, 2, 3]
    assert model.chain(0) == []


def test_masses_centres_and_inertias_hand_worked(config, model) -> None:
    """Each link's mass, centre of mass and default box inertia from the default robot's
    numbers (boxes: thigh 8x8x30 cm, shank 7x7x30, foot 18x10x5, pelvis 12x22x8, torso
    14x24x40, motors 4 cm cubes)."""

    def box(m, a, b, c):
        return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)

    motor = (0.2, (0, 0, 0), box(0.2, 0.04, 0.04, 0.04))
    want = [
        (4.0, (0, 0, 0.04), box(4.0, 0.12, 0.22, 0.08)),
        *[
            motor,
            motor,
            (2.5, (0, 0, -0.15), box(2.5, 0.08, 0.08, 0.30)),
            (1.8, (0, 0, -0.15), box(1.8, 0.07, 0.07, 0.30)),
            motor,
            (0.6, (0.03, 0, -0.025), box(0.6, 0.18, 0.10, 0.05)),
        ]
        * 2,
        motor,
        (10.0, (0, 0, 0.2), box(10.0, 0.14, 0.24, 0.40)),
    ]
    for link, (mass, com, inertia) in zip(model.links, want, strict=True):
        assert link.mass == pytest.approx(mass), link.name
        assert link.com == pytest.approx(com), link.name
        assert link.inertia == pytest.approx(inertia, rel=1e-12), link.name
    assert model.mass == pytest.approx(25.2) == pytest.approx(config.robot.total_mass)
    assert model.links[3].size == pytest.approx((0.08, 0.08, 0.30))
    assert model.links[4].size == pytest.approx((0.07, 0.07, 0.30))
    assert model.links[6].size == pytest.approx((0.18, 0.10, 0.05))
    assert model.links[0].size == pytest.approx((0.12, 0.22, 0.08))
    assert model.links[14].size == pytest.approx((0.14, 0.24, 0.40))
    for i in (1, 2, 5, 7, 8, 11, 13):
        assert model.links[i].size == pytest.approx((0.04, 0.04, 0.04))
    assert box_inertia(12.0, (1.0, 2.0, 3.0)) == pytest.approx((13.0, 10.0, 5.0))


def test_inertia_overrides_and_lengths_reach_the_model() -> None:
    """Inertias given in the scenario replace the boxes; lengths, foot and limits pass on."""
    text = """name: t
kind: biped
robot:
  thigh_length: 0.34
  shank_length: 0.28
  ankle_height: 0.06
  hip_width: 0.2
  knee_min: 0.1
  pelvis: {mass: 3.0, inertia: [0.11, 0.12, 0.13]}
  torso: {mass: 9.0, inertia: [0.21, 0.22, 0.23]}
  thigh: {mass: 2.0, inertia: [0.031, 0.032, 0.033]}
  shank: {mass: 1.5, inertia: [0.041, 0.042, 0.043]}
  foot: {mass: 0.7, inertia: [0.0051, 0.0052, 0.0053], l_af: 0.13, l_ab: 0.07, l_fw: 0.11}
limits:
  knee: [0.05, 2.3]
  hip_yaw: [-0.7, 0.6]
  torso_roll: [-0.3, 0.2]
"""
    cfg = parse_scenario(text)
    m = build_model(cfg)
    got = {link.name: link.inertia for link in m.links}
    assert got["pelvis"] == (0.11, 0.12, 0.13) and got["torso"] == (0.21, 0.22, 0.23)
    assert got["l_thigh"] == got["r_thigh"] == (0.031, 0.032, 0.033)
    assert got["l_shank"] == got["r_shank"] == (0.041, 0.042, 0.043)
    assert got["l_foot"] == got["r_foot"] == (0.0051, 0.0052, 0.0053)
    assert (m.thigh, m.shank, m.ankle_height, m.hip_width) == (0.34, 0.28, 0.06, 0.2)
    assert (m.l_af, m.l_ab, m.l_fw, m.knee_min) == (0.13, 0.07, 0.11, 0.1)
    assert m.links[LEFT_FOOT_LINK].com == pytest.approx((0.03, 0.0, -0.03))
    assert m.links[LEFT_FOOT_LINK].size == pytest.approx((0.20, 0.11, 0.06))
    assert m.links[1].offset == pytest.approx((0, 0.1, 0))
    assert m.links[3].com == pytest.approx((0, 0, -0.17))
    assert m.links[5].offset == pytest.approx((0, 0, -0.28))
    assert m.reach == pytest.approx(math.sqrt(0.34**2 + 0.28**2 + 2 * 0.34 * 0.28 * math.cos(0.1)))
    assert m.limits.shape == (14, 2)
    assert tuple(m.limits[3]) == (0.05, 2.3) and tuple(m.limits[9]) == (0.05, 2.3)
    assert tuple(m.limits[0]) == (-0.7, 0.6) and tuple(m.limits[6]) == (-0.7, 0.6)
    assert tuple(m.limits[13]) == (-0.3, 0.2)
    for j, name in enumerate(LIMIT_NAMES):
        assert tuple(m.limits[j]) == tuple(getattr(cfg.limits, name)), name


def test_reach_and_sole_corners_hand_worked(model) -> None:
    """Reach by the law of cosines at the least knee bend; the sole's corners, toe first."""
    assert model.reach == pytest.approx(math.sqrt(0.18 + 0.18 * math.cos(0.08)))
    np.testing.assert_allclose(
        model.sole_corners(),
        [[0.12, 0.05, -H], [0.12, -0.05, -H], [-0.06, -0.05, -H], [-0.06, 0.05, -H]],
    )


# -- forward kinematics -------------------------------------------------------------------------


def test_zero_pose_hand_worked(model) -> None:
    """At q = 0 every frame is the pelvis frame, the legs hang straight under the hips and
    the world axes are the signed joint axes."""
    p0 = np.array([0.1, -0.2, 0.7])
    p, R, z = _fk(model, np.zeros(14), p0)
    hip_l, hip_r = p0 + np.array([0, W2, 0]), p0 - np.array([0, W2, 0])
    want = [
        p0,
        hip_l,
        hip_l,
        hip_l,
        hip_l - np.array([0, 0, A]),
        hip_l - np.array([0, 0, A + B]),
        hip_l - np.array([0, 0, A + B]),
    ]
    want += [
        hip_r,
        hip_r,
        hip_r,
        hip_r - np.array([0, 0, A]),
        hip_r - np.array([0, 0, A + B]),
        hip_r - np.array([0, 0, A + B]),
    ]
    want += [p0 + np.array([0, 0, WAIST])] * 2
    np.testing.assert_allclose(p, want, atol=1e-15)
    np.testing.assert_allclose(R, np.broadcast_to(np.eye(3), (15, 3, 3)), atol=1e-15)
    ex, ey, ez = np.eye(3)
    axes = [0 * ex, ez, ex, ey, ey, ey, ex, -ez, -ex, ey, ey, ey, -ex, ey, ex]
    np.testing.assert_allclose(z, axes, atol=1e-15)


@pytest.mark.parametrize(
    ("joint", "angle", "link", "offset"),
    [
        (3, math.pi / 2, 5, (-B, W2, -A)),  # left knee: the shank points backwards
        (9, math.pi / 2, 11, (-B, -W2, -A)),  # right knee alike
        (2, -math.pi / 2, 5, (A + B, W2, 0)),  # left hip flexion: the leg points forward
        (1, math.pi / 2, 5, (0, W2 + A + B, 0)),  # left hip roll: out to the left
        (7, math.pi / 2, 11, (0, -W2 - A - B, 0)),  # right hip roll (mirrored): out to the right
        (0, math.pi / 2, 5, (0, W2, -A - B)),  # a hip yaw alone moves no ankle
        (12, math.pi / 2, 14, (0, 0, WAIST)),  # torso pitch turns the torso, not its joint
    ],
)
def test_single_joint_at_90_degrees(model, joint, angle, link, offset) -> None:
    """One joint at +-90 degrees, the others zero: joint origins where a drawing puts them."""
    q = np.zeros(14)
    q[joint] = angle
    p, _, _ = _fk(model, q)
    np.testing.assert_allclose(p[link], offset, atol=1e-15)


def test_single_joint_rotations_and_turned_pelvis(model) -> None:
    """Frames below a turned joint are rotated about its signed axis; a pelvis turned 90
    degrees to the left puts the left hip behind it, and tilted pelvises carry the legs."""
    q = np.zeros(14)
    q[0], q[6], q[12] = 0.4, 0.4, 0.3
    _, R, _ = _fk(model, q)
    np.testing.assert_allclose(R[6], _rz(0.4), atol=1e-15)
    np.testing.assert_allclose(R[12], _rz(-0.4), atol=1e-15)  # right yaw about -z
    np.testing.assert_allclose(R[14], _ry(0.3), atol=1e-15)
    q = np.zeros(14)
    q[5], q[11], q[13] = 0.2, 0.2, -0.25
    _, R, _ = _fk(model, q)
    np.testing.assert_allclose(R[6], _rx(0.2), atol=1e-15)
    np.testing.assert_allclose(R[12], _rx(-0.2), atol=1e-15)
    np.testing.assert_allclose(R[14], _rx(-0.25), atol=1e-15)
    q = np.zeros(14)
    q[3] = math.pi / 2
    q[0] = math.pi / 2
    p, _, _ = _fk(model, q)
    np.testing.assert_allclose(p[5], (0, W2 - B, -A), atol=1e-15)  # shank yawed to the right
    p0 = np.array([1.0, 2.0, 0.6])
    p, R, _ = _fk(model, np.zeros(14), p0, _rz(math.pi / 2))
    np.testing.assert_allclose(p[1], p0 + np.array([-W2, 0, 0]), atol=1e-15)
    np.testing.assert_allclose(p[7], p0 + np.array([W2, 0, 0]), atol=1e-15)
    r0 = _rz(0.7) @ _ry(0.2) @ _rx(-0.3)
    p, R, _ = _fk(model, np.zeros(14), p0, r0)
    np.testing.assert_allclose(p[6], p0 + r0 @ [0, W2, -A - B], atol=1e-14)
    np.testing.assert_allclose(p[14], p0 + r0 @ [0, 0, WAIST], atol=1e-14)
    np.testing.assert_allclose(R[9], r0, atol=1e-15)


def test_right_leg_is_the_mirror_image_of_the_left(model) -> None:
    """With the same angles in both legs the right leg's points are the left's mirrored
    (y -> -y) in the pelvis frame: the docstring's theta_right = theta_left convention."""
    rng = np.random.default_rng(21)
    S = np.diag([1.0, -1.0, 1.0])
    for _ in range(10):
        q = np.zeros(14)
        q[0:6] = rng.uniform(-0.6, 0.6, 6)
        q[6:12] = q[0:6]
        p, R, _ = _fk(model, q)
        for left, right in zip(range(1, 7), range(7, 13), strict=True):
            np.testing.assert_allclose(p[right], S @ p[left], atol=1e-14)
            np.testing.assert_allclose(R[right], S @ R[left] @ S, atol=1e-14)


def test_centre_of_mass_hand_worked_at_the_zero_pose(model) -> None:
    """Sum of the link masses at their centres, written out for the default robot."""
    p0 = np.array([0.3, -0.1, 0.65])
    kin = dy.forward_kinematics(sp.NP, model, tuple(p0), sp.I3, [0.0] * 14)
    legs = 2 * (2.5 * -0.15 + 1.8 * -0.45 + 0.2 * -0.6 + 0.6 * -0.625)
    z = (4 * 0.04 + 10 * 0.28 + 0.2 * 0.08 + legs) / 25.2
    want = p0 + np.array([2 * 0.6 * 0.03 / 25.2, 0.0, z])
    np.testing.assert_allclose(np.asarray(dy.centre_of_mass(model, kin), float), want, atol=1e-15)
    q = np.zeros(14)
    q[12] = math.pi / 2  # torso pitched forward: its 10 kg move 0.2 m along x, down 0.2
    kin = dy.forward_kinematics(sp.NP, model, tuple(p0), sp.I3, list(q))
    got = np.asarray(dy.centre_of_mass(model, kin), float)
    np.testing.assert_allclose(
        got, want + np.array([10 * 0.2 / 25.2, 0, -10 * 0.2 / 25.2]), atol=1e-15
    )


def test_joint_axes_and_contact_torques_against_finite_differences(model) -> None:
    """The world joint axis is the angular velocity of a link per unit joint rate, the joint
    origin does not move with its own joint, and contact_torques is J^T w: the virtual work
    of the wrench, by central differences of the forward kinematics."""
    rng = np.random.default_rng(22)
    h = 1e-6
    for _ in range(4):
        q = rng.uniform(-0.5, 0.5, 14)
        q[[3, 9]] = rng.uniform(0.2, 1.4, 2)
        p0 = rng.normal(size=3) * 0.2 + [0, 0, 0.6]
        r0 = _rz(rng.uniform(-3, 3)) @ _ry(rng.uniform(-0.3, 0.3)) @ _rx(rng.uniform(-0.3, 0.3))
        p, R, z = _fk(model, q, p0, r0)
        for i in range(1, 15):
            e = np.zeros(14)
            e[i - 1] = h
            pp, Rp, _ = _fk(model, q + e, p0, r0)
            pm, Rm, _ = _fk(model, q - e, p0, r0)
            np.testing.assert_allclose(_vee((Rp[i] - Rm[i]) / (2 * h) @ R[i].T), z[i], atol=1e-8)
            np.testing.assert_allclose(pp[i], pm[i], atol=1e-12)
        dyn = dy.rnea(
            sp.NP, model, _mat(r0), sp.ZERO, sp.ZERO, sp.ZERO, list(q), [0.0] * 14, [0.0] * 14
        )
        for link in (LEFT_FOOT_LINK, RIGHT_FOOT_LINK, TORSO_LINK, 4):
            local = rng.normal(size=3) * 0.1
            force, moment = rng.normal(size=3) * 50, rng.normal(size=3) * 5
            point = p[link] + R[link] @ local
            got = dy.contact_torques(
                model, dyn, link, _mat(R[link]), tuple(p[link]), tuple(force), tuple(point),
                tuple(moment),
            )  # fmt: skip
            assert sorted(got) == model.chain(link)
            for j in model.chain(link):
                e = np.zeros(14)
                e[j] = h
                pp, Rp, _ = _fk(model, q + e, p0, r0)
                pm, Rm, _ = _fk(model, q - e, p0, r0)
                dpoint = (pp[link] + Rp[link] @ local - pm[link] - Rm[link] @ local) / (2 * h)
                omega = _vee((Rp[link] - Rm[link]) / (2 * h) @ R[link].T)
                want = force @ dpoint + moment @ omega
                assert float(got[j]) == pytest.approx(want, abs=1e-6), (link, j)


# -- leg inverse kinematics ----------------------------------------------------------------------


def _random_leg_targets(model, rng, n):
    """Pelvis poses (turned and tilted), and for each a reachable ankle and foot rotation
    (turned and tilted) for the left leg."""
    for _ in range(n):
        p0 = rng.normal(size=3) * 0.5 + [0, 0, 0.6]
        r0 = _rz(rng.uniform(-3, 3)) @ _ry(rng.uniform(-0.3, 0.3)) @ _rx(rng.uniform(-0.2, 0.2))
        hip = p0 + r0 @ [0, W2, 0]
        dist = rng.uniform(0.3, 0.97 * model.reach)
        down = r0 @ (_rz(rng.uniform(-0.4, 0.4)) @ _ry(rng.uniform(-0.4, 0.4)) @ [0, 0, -1.0])
        ankle = hip + dist * down
        r_foot = r0 @ _rz(rng.uniform(-0.6, 0.6)) @ _ry(rng.uniform(-0.3, 0.3))
        r_foot = r_foot @ _rx(rng.uniform(-0.25, 0.25))
        yield p0, r0, hip, ankle, r_foot, dist


def test_leg_ik_reaches_random_turned_and_tilted_targets(model) -> None:
    """FK(IK(target)) = target for both legs: ankle position and foot rotation, with the
    pelvis and the feet turned and tilted, and the distance returned is the hip-ankle one."""
    rng = np.random.default_rng(23)
    S = np.diag([1.0, -1.0, 1.0])
    for p0, r0, hip, ankle, r_foot, dist in _random_leg_targets(model, rng, 40):
        angles, d = dy.leg_ik(sp.NP, model, tuple(hip), _mat(r0), tuple(ankle), _mat(r_foot))
        q = np.zeros(14)
        q[0:6] = [float(a) for a in angles]
        p, R, _ = _fk(model, q, p0, r0)
        np.testing.assert_allclose(p[LEFT_FOOT_LINK], ankle, atol=1e-10)
        np.testing.assert_allclose(R[LEFT_FOOT_LINK], r_foot, atol=1e-10)
        assert float(d) == pytest.approx(dist)
        # the right leg: the mirror-image target, relative to its own hip
        rp0 = S @ p0
        rr0, rr_foot = S @ r0 @ S, S @ r_foot @ S
        r_hip, r_ankle = S @ hip, S @ ankle
        angles, d = dy.right_leg_ik(
            sp.NP, model, tuple(r_hip), _mat(rr0), tuple(r_ankle), _mat(rr_foot)
        )
        q = np.zeros(14)
        q[6:12] = [float(a) for a in angles]
        p, R, _ = _fk(model, q, rp0, rr0)
        np.testing.assert_allclose(p[7], r_hip, atol=1e-12)
        np.testing.assert_allclose(p[RIGHT_FOOT_LINK], r_ankle, atol=1e-10)
        np.testing.assert_allclose(R[RIGHT_FOOT_LINK], rr_foot, atol=1e-10)
        assert float(d) == pytest.approx(dist)


def test_leg_ik_out_of_reach_holds_the_knee_limits(model) -> None:
    """Beyond the reach the knee stays at its least bend, too close at acos(-0.99); the
    returned distance tells how far the target was."""
    r0 = np.eye(3)
    hip = np.array([0.0, W2, 0.0])
    for dist, knee in ((0.7, model.knee_min), (0.9, model.knee_min), (0.02, math.acos(-0.99))):
        ankle = hip + np.array([0.01, 0.0, -dist])
        angles, d = dy.leg_ik(sp.NP, model, tuple(hip), _mat(r0), tuple(ankle), _mat(r0))
        assert float(angles[3]) == pytest.approx(knee)
        assert float(d) == pytest.approx(math.hypot(0.01, dist))
    # at the least bend exactly the target is still reached
    ankle = hip + np.array([0.0, 0.0, -0.999999 * model.reach])
    angles, _ = dy.leg_ik(sp.NP, model, tuple(hip), _mat(r0), tuple(ankle), _mat(r0))
    q = np.zeros(14)
    q[0:6] = [float(a) for a in angles]
    p, _, _ = _fk(model, q)
    np.testing.assert_allclose(p[LEFT_FOOT_LINK], ankle, atol=1e-6)


def test_leg_ik_hand_worked_crouch(model) -> None:
    """Ankle 0.3 sqrt(2) straight below the hip, foot flat: knee 90 degrees, hip and ankle
    pitch -45 each (thigh forward, shank back), no yaw or roll."""
    hip = (0.0, W2, 0.0)
    ankle = (0.0, W2, -A * math.sqrt(2))
    angles, _ = dy.leg_ik(sp.NP, model, hip, sp.I3, ankle, sp.I3)
    want = [0.0, 0.0, -math.pi / 4, math.pi / 2, -math.pi / 4, 0.0]
    np.testing.assert_allclose([float(a) for a in angles], want, atol=1e-12)


# -- Newton-Euler against Exudyn's KinematicTree -------------------------------------------------


def _exudyn_tree(model, gravity):
    """Exudyn's floating-base KinematicTree of the model (Px, Py, Pz, Rz, Ry, Rx, joints) and
    a solver to ask it for M(q) and the right-hand side at a state."""
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    types = [exu.JointType.PrismaticX, exu.JointType.PrismaticY, exu.JointType.PrismaticZ]
    types += [exu.JointType.RevoluteZ, exu.JointType.RevoluteY, exu.JointType.RevoluteX]
    parents, offsets = [-1, 0, 1, 2, 3, 4], [[0.0, 0.0, 0.0]] * 6
    masses, inertias, coms = [0.0] * 5, [np.zeros((3, 3))] * 5, [[0.0, 0.0, 0.0]] * 5
    revolute = (exu.JointType.RevoluteX, exu.JointType.RevoluteY, exu.JointType.RevoluteZ)
    for i, link in enumerate(model.links):
        if i > 0:
            types.append(revolute[link.axis])
            parents.append(5 + link.parent)
            offsets.append(list(link.offset))
        masses.append(link.mass)
        inertias.append(np.diag(link.inertia))
        coms.append(list(link.com))
    n = len(types)
    node = mbs.AddNode(
        eii.NodeGenericODE2(
            referenceCoordinates=[0.0] * n,
            initialCoordinates=[0.0] * n,
            initialCoordinates_t=[0.0] * n,
            numberOfODE2Coordinates=n,
        )
    )
    mbs.AddObject(
        eii.ObjectKinematicTree(
            nodeNumber=node,
            jointTypes=types,
            linkParents=parents,
            jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
            jointOffsets=exu.Vector3DList(offsets),
            linkInertiasCOM=exu.Matrix3DList(inertias),
            linkCOMs=exu.Vector3DList(coms),
            linkMasses=masses,
            gravity=list(gravity),
        )
    )
    mbs.Assemble()
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, exu.SimulationSettings())
    return mbs, solver


def _exudyn_forces(mbs, solver, u, ud, udd) -> np.ndarray:
    """Generalised forces that give accelerations udd at (u, ud): M udd - RHS."""
    current = exu.ConfigurationType.Current
    mbs.systemData.SetODE2Coordinates(list(u), configuration=current)
    mbs.systemData.SetODE2Coordinates_t(list(ud), configuration=current)
    solver.ComputeMassMatrix(mbs)
    M = np.array(solver.GetSystemMassMatrix())
    solver.ComputeODE2RHS(mbs)
    return M @ udd - np.array(solver.GetSystemResidual())


def _base_motion(u, ud, udd):
    """Pelvis rotation, angular velocity and acceleration (world) of Euler angles z-y-x."""
    psi, th, ph = u[3:6]
    dpsi, dth, dph = ud[3:6]
    ddpsi, ddth, ddph = udd[3:6]
    ez, ey, ex = np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]
    r1, r2 = _rz(psi), _rz(psi) @ _ry(th)
    a1, a2, a3 = ez, r1 @ ey, r2 @ ex
    w01 = dpsi * a1
    w02 = w01 + dth * a2
    w = w02 + dph * a3
    alpha = ddpsi * a1 + ddth * a2 + dth * np.cross(w01, a2) + ddph * a3 + dph * np.cross(w02, a3)
    return r2 @ _rx(ph), w, alpha, (a1, a2, a3)


def test_newton_euler_equals_exudyn_kinematic_tree(model) -> None:
    """Joint torques and the base wrench of rnea equal Exudyn's M(q) qdd - rhs(q, qd) for the
    same tree, at random floating states: pelvis turning (yaw rate), tilting and moving, all
    joints moving and accelerating, gravity along z and tilted."""
    rng = np.random.default_rng(24)
    signs = np.array([link.sign for link in model.links[1:]])
    for gravity in (None, (1.3, -0.8, -9.5)):  # None: rnea's default, 9.81 downwards
        extra = {} if gravity is None else {"gravity": gravity}
        gravity = (0.0, 0.0, -9.81) if gravity is None else gravity
        mbs, solver = _exudyn_tree(model, gravity)
        for _ in range(4):
            q, qd, qdd = rng.uniform(-0.6, 0.6, 14), rng.uniform(-2, 2, 14), rng.normal(size=14) * 3
            base = np.concatenate(
                [rng.normal(size=3), rng.uniform(-3, 3, 1), rng.uniform(-0.4, 0.4, 2)]
            )
            base_d = rng.normal(size=6) * [0.5, 0.5, 0.5, 1.5, 0.8, 0.8]
            base_dd = rng.normal(size=6) * 2
            u = np.concatenate([base, signs * q])
            ud = np.concatenate([base_d, signs * qd])
            udd = np.concatenate([base_dd, signs * qdd])
            Q = _exudyn_forces(mbs, solver, u, ud, udd)
            r0, w0, alpha0, axes = _base_motion(u, ud, udd)
            dyn = dy.rnea(
                sp.NP, model, _mat(r0), tuple(w0), tuple(base_dd[:3]), tuple(alpha0),
                list(q), list(qd), list(qdd), **extra,
            )  # fmt: skip
            tau = np.array([float(t) for t in dyn.tau])
            np.testing.assert_allclose(signs * tau, Q[6:], atol=1e-9)
            np.testing.assert_allclose(np.asarray(dyn.f0, float), Q[0:3], atol=1e-9)
            n0 = np.asarray(dyn.n0, float)
            np.testing.assert_allclose([n0 @ a for a in axes], Q[3:6], atol=1e-9)


def test_centre_of_mass_equals_exudyn_gravity_moment(model) -> None:
    """At rest with the pelvis level, Exudyn's gravity moment about the pelvis axes is
    M g times the centre of mass's lever: its x and y at random joint angles."""
    mbs, solver = _exudyn_tree(model, (0.0, 0.0, -9.81))
    rng = np.random.default_rng(25)
    for _ in range(5):
        q = rng.uniform(-0.8, 0.8, 14)
        p0 = rng.normal(size=3)
        signs = np.array([link.sign for link in model.links[1:]])
        u = np.concatenate([p0, [0.0, 0.0, 0.0], signs * q])
        Q = -_exudyn_forces(mbs, solver, u, np.zeros(20), np.zeros(20))  # gravity's forces
        weight = 9.81 * model.mass
        kin = dy.forward_kinematics(sp.NP, model, tuple(p0), sp.I3, list(q))
        com = np.asarray(dy.centre_of_mass(model, kin), float)
        assert Q[2] == pytest.approx(-weight)
        assert Q[4] == pytest.approx(weight * (com[0] - p0[0]), abs=1e-10)  # about y
        assert Q[5] == pytest.approx(-weight * (com[1] - p0[1]), abs=1e-10)  # about x


# -- the pelvis motion the Newton-Euler is fed (turning gait) -----------------------------------


@pytest.mark.parametrize("turn", [0.4, -0.3])
def test_turning_pelvis_velocity_and_acceleration_are_its_derivatives(turn) -> None:
    """The gait's pelvis velocity, angular velocity and acceleration (with the Coriolis and
    centripetal terms of the turning frame) equal central differences of its position and
    velocity, at random gait parameters, in every segment, turning left and right."""
    cfg = parse_scenario("name: t\nkind: biped\n", overrides=[f"gait.turn={turn}"])
    s = gait.make_setup(cfg)
    xl, xu = gait.bounds(s, cfg)
    rng = np.random.default_rng(26)
    h = 1e-5
    for _ in range(3):
        P = [np.float64(v) for v in xl + (xu - xl) * rng.random(9)]
        for seg in range(4):
            ta, tb = gait.segment_span(s, P[0], seg)
            t = ta + rng.uniform(0.2, 0.8) * (tb - ta)
            pel = gait.pelvis(sp.NP, s, P, seg, t)
            plus, minus = gait.pelvis(sp.NP, s, P, seg, t + h), gait.pelvis(sp.NP, s, P, seg, t - h)
            v = (np.array(plus.p) - np.array(minus.p)) / (2 * h)
            a = (np.array(plus.v) - np.array(minus.v)) / (2 * h)
            np.testing.assert_allclose(np.array(pel.v, float), v, atol=1e-7)
            np.testing.assert_allclose(np.array(pel.a, float), a, atol=1e-6)
            Rp, Rm, R = (np.array(x.R, float) for x in (plus, minus, pel))
            np.testing.assert_allclose(
                np.array(pel.w, float), _vee((Rp - Rm) / (2 * h) @ R.T), atol=1e-8
            )
            alpha = (np.array(plus.w, float) - np.array(minus.w, float)) / (2 * h)
            np.testing.assert_allclose(np.array(pel.alpha, float), alpha, atol=1e-8)
            assert float(pel.w[2]) == pytest.approx(turn / s.T)
