"""SE(2) and SE(3) transforms against independent references: Rodrigues' formula for
rotation matrices, quaternions built from axis and angle by definition, hand-worked poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.core import transforms as tf


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix by `angle` about unit `axis` (Rodrigues)."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _quat(axis: np.ndarray, angle: float) -> np.ndarray:
    """(x, y, z, w) of the rotation by `angle` about unit `axis`, by definition."""
    return np.array([*(math.sin(0.5 * angle) * axis), math.cos(0.5 * angle)])


def _random_rotations(seed: int, n: int):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        yield axis, float(rng.uniform(-math.pi, math.pi))


def _same_rotation(q, expected) -> None:
    """Equal as rotations: q and -q are the same one."""
    q, expected = np.asarray(q, float), np.asarray(expected, float)
    assert min(np.abs(q - expected).max(), np.abs(q + expected).max()) < 1e-12, (q, expected)


def _rx(a):
    return _rodrigues(np.array([1.0, 0, 0]), a)


def _ry(a):
    return _rodrigues(np.array([0, 1.0, 0]), a)


def _rz(a):
    return _rodrigues(np.array([0, 0, 1.0]), a)


# -- SE(2) --------------------------------------------------------------------------------------


def test_planar_rotation_turns_x_towards_y() -> None:
    """rot(pi/2) maps x onto y and y onto -x; rot(theta) matches the 3D rotation about z."""
    np.testing.assert_allclose(tf.rot(math.pi / 2) @ [1.0, 0.0], [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(tf.rot(math.pi / 2) @ [0.0, 1.0], [-1.0, 0.0], atol=1e-15)
    for theta in (-2.5, -0.3, 0.0, 0.7, 3.0):
        np.testing.assert_allclose(tf.rot(theta), _rz(theta)[:2, :2], atol=1e-15)


def test_wrap_lands_in_half_open_interval() -> None:
    """wrap keeps the angle modulo 2 pi and lands in [-pi, pi) (pi itself goes to -pi)."""
    rng = np.random.default_rng(11)
    a = rng.uniform(-20, 20, 200)
    w = np.asarray(tf.wrap(a))
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    assert float(tf.wrap(math.pi)) == pytest.approx(-math.pi)
    assert float(tf.wrap(0.5)) == pytest.approx(0.5)
    assert float(tf.wrap(-0.5 - 4 * math.pi)) == pytest.approx(-0.5)


def test_planar_pose_hand_worked_and_round_trip() -> None:
    """A body at (1, 2) turned 90 degrees: its point (1, 0) is at (1, 3); west-bound (pi) too;
    to_body inverts to_world at random poses."""
    np.testing.assert_allclose(
        tf.to_world((1.0, 2.0, math.pi / 2), np.array([1.0, 0.0])), [1, 3], atol=1e-15
    )
    np.testing.assert_allclose(
        tf.to_world((1.0, 2.0, math.pi), np.array([[1.0, 0.5], [0.0, -1.0]])),
        [[0.0, 1.5], [1.0, 3.0]],
        atol=1e-12,
    )
    np.testing.assert_allclose(
        tf.to_body((1.0, 2.0, math.pi / 2), np.array([1.0, 3.0])), [1, 0], atol=1e-15
    )
    rng = np.random.default_rng(5)
    for _ in range(20):
        pose = rng.uniform([-5, -5, -math.pi], [5, 5, math.pi])
        pts = rng.normal(size=(7, 2))
        world = tf.to_world(pose, pts)
        # independent: x_w = x + c px - s py, y_w = y + s px + c py
        c, s = math.cos(pose[2]), math.sin(pose[2])
        ref = np.column_stack(
            [pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]]
        )
        np.testing.assert_allclose(world, ref, atol=1e-12)
        np.testing.assert_allclose(tf.to_body(pose, world), pts, atol=1e-12)


def test_cross2_is_the_z_of_the_3d_cross_product() -> None:
    """cross2 agrees with numpy's 3D cross product of the vectors lifted into the plane."""
    rng = np.random.default_rng(6)
    a, b = rng.normal(size=(2, 9, 2))
    ref = np.cross(np.pad(a, ((0, 0), (0, 1))), np.pad(b, ((0, 0), (0, 1))))[:, 2]
    np.testing.assert_allclose(tf.cross2(a, b), ref, atol=1e-14)
    assert tf.cross2(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == 1.0


# -- SE(3) --------------------------------------------------------------------------------------


def test_quat_to_matrix_is_rodrigues() -> None:
    """The matrix of the quaternion of (axis, angle) is Rodrigues' rotation of (axis, angle)."""
    for axis, angle in _random_rotations(1, 40):
        np.testing.assert_allclose(tf.quat_to_matrix(_quat(axis, angle)), _rodrigues(axis, angle))
    np.testing.assert_allclose(tf.quat_to_matrix(tf.IDENTITY_QUAT), np.eye(3))


def test_quat_product_is_the_product_of_rotations_both_orders() -> None:
    """R(a * b) = R(a) R(b) and R(b * a) = R(b) R(a) on random unit quaternions (a wrong sign
    in any term of the product breaks one of them); the product of unit ones is unit."""
    rots = list(_random_rotations(2, 40))
    for (ua, ta), (ub, tb) in zip(rots[::2], rots[1::2], strict=True):
        a, b = _quat(ua, ta), _quat(ub, tb)
        ra, rb = _rodrigues(ua, ta), _rodrigues(ub, tb)
        np.testing.assert_allclose(tf.quat_to_matrix(tf.quat_multiply(a, b)), ra @ rb, atol=1e-12)
        np.testing.assert_allclose(tf.quat_to_matrix(tf.quat_multiply(b, a)), rb @ ra, atol=1e-12)
        assert np.linalg.norm(tf.quat_multiply(a, b)) == pytest.approx(1.0)
        # as quaternions: about one axis the product adds the angles
        _same_rotation(tf.quat_multiply(_quat(ua, ta), _quat(ua, tb)), _quat(ua, ta + tb))


def test_quat_product_hand_worked() -> None:
    """i j = k, j i = -k, and a quarter turn about z after one about x."""
    i, j, k = (1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0)
    assert tf.quat_multiply(i, j) == pytest.approx(k)
    assert tf.quat_multiply(j, i) == pytest.approx((0.0, 0.0, -1.0, 0.0))
    assert tf.quat_multiply(j, k) == pytest.approx(i)
    assert tf.quat_multiply(k, i) == pytest.approx(j)
    assert tf.quat_multiply(i, i) == pytest.approx((0.0, 0.0, 0.0, -1.0))
    qz, qx = tf.quat_from_yaw(math.pi / 2), tf.quat_from_rpy(math.pi / 2, 0.0, 0.0)
    # first x, then z: y -> z -> z
    assert tf.quat_rotate(tf.quat_multiply(qz, qx), (0, 1, 0)) == pytest.approx((0, 0, 1))
    # first z, then x: y -> -x -> -x
    assert tf.quat_rotate(tf.quat_multiply(qx, qz), (0, 1, 0)) == pytest.approx((-1, 0, 0))


def test_quat_rotate_is_the_matrix_times_the_vector() -> None:
    """Rotating a vector by q is Rodrigues' matrix times it (also for non-unit lengths)."""
    rng = np.random.default_rng(3)
    for axis, angle in _random_rotations(3, 40):
        v = rng.normal(size=3) * rng.uniform(0.1, 10)
        got = tf.quat_rotate(_quat(axis, angle), v)
        np.testing.assert_allclose(got, _rodrigues(axis, angle) @ v, atol=1e-12)
    assert tf.quat_rotate(tf.quat_from_yaw(math.pi / 2), (1, 0, 0)) == pytest.approx((0, 1, 0))


def test_quat_from_matrix_round_trips_on_every_branch() -> None:
    """matrix -> quaternion -> matrix is the identity, w >= 0, on random rotations and on
    half turns about x, y and z (each of Shepperd's four branches)."""
    cases = list(_random_rotations(4, 60))
    for k in range(3):
        axis = np.eye(3)[k]
        cases += [(axis, math.pi), (axis, 0.9 * math.pi), (axis, -0.95 * math.pi)]
        near = np.eye(3)[k] + 0.05 * np.eye(3)[(k + 1) % 3]
        cases.append((near / np.linalg.norm(near), 0.97 * math.pi))
    branches = set()
    for axis, angle in cases:
        R = _rodrigues(axis, angle)
        q = tf.quat_from_matrix(R)
        assert q[3] >= 0.0
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(tf.quat_to_matrix(q), R, atol=1e-12)
        _same_rotation(q, _quat(axis, angle))
        d = np.diag(R)
        branches.add(
            "trace" if np.trace(R) > 0 else ("xyz"[int(np.argmax(d))] if max(d) > 0 else "?")
        )
    assert branches >= {"trace", "x", "y", "z"}
    assert tf.quat_from_matrix(np.eye(3)) == pytest.approx(tf.IDENTITY_QUAT)


def test_quat_from_matrix_picks_w_nonnegative() -> None:
    """A half turn just past pi comes back with w >= 0 (the sign flipped), on every branch."""
    for k in range(3):
        axis = np.eye(3)[k] + 0.1 * np.eye(3)[(k + 2) % 3]
        axis /= np.linalg.norm(axis)
        R = _rodrigues(axis, 1.1 * math.pi)  # = rotation by -0.9 pi
        q = tf.quat_from_matrix(R)
        np.testing.assert_allclose(q, -_quat(axis, 1.1 * math.pi), atol=1e-12)


def test_quat_from_matrix_off_diagonal_sum_branches() -> None:
    """On the x, y and z branches each component is checked against the definition for an
    axis with all three components (so the sums R_ij + R_ji matter)."""
    for k in range(3):
        axis = np.array([0.3, -0.4, 0.5])
        axis[k] = 2.0
        axis /= np.linalg.norm(axis)
        for angle in (0.8 * math.pi, -0.85 * math.pi):
            q = tf.quat_from_matrix(_rodrigues(axis, angle))
            _same_rotation(q, _quat(axis, angle))


def test_quat_from_yaw_and_rpy_are_the_fixed_axis_products() -> None:
    """quat_from_rpy is Rz(yaw) Ry(pitch) Rx(roll); quat_from_yaw is Rz(yaw)."""
    rng = np.random.default_rng(8)
    for _ in range(30):
        roll, pitch, yaw = rng.uniform(-3, 3, 3)
        R = _rz(yaw) @ _ry(pitch) @ _rx(roll)
        np.testing.assert_allclose(tf.quat_to_matrix(tf.quat_from_rpy(roll, pitch, yaw)), R)
        np.testing.assert_allclose(tf.quat_to_matrix(tf.quat_from_yaw(yaw)), _rz(yaw))
        _same_rotation(tf.quat_from_yaw(yaw), _quat(np.array([0, 0, 1.0]), yaw))
    np.testing.assert_allclose(tf.quat_from_rpy(0.4, 0, 0), _quat(np.array([1.0, 0, 0]), 0.4))
    np.testing.assert_allclose(tf.quat_from_rpy(0, 0.4, 0), _quat(np.array([0, 1.0, 0]), 0.4))
    np.testing.assert_allclose(tf.quat_from_rpy(0, 0, 0.4), _quat(np.array([0, 0, 1.0]), 0.4))


def test_quat_between_is_the_shortest_rotation() -> None:
    """quat_between(a, b) turns a onto b's direction about a x b by the angle between them,
    for random vectors of any length, and for opposite and equal directions."""
    rng = np.random.default_rng(9)
    for _ in range(40):
        a, b = rng.normal(size=(2, 3)) * rng.uniform(0.01, 20, (2, 1))
        q = tf.quat_between(a, b)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        u, v = a / np.linalg.norm(a), b / np.linalg.norm(b)
        np.testing.assert_allclose(tf.quat_rotate(q, u), v, atol=1e-12)
        axis = np.cross(u, v) / np.linalg.norm(np.cross(u, v))
        _same_rotation(q, _quat(axis, math.acos(np.clip(u @ v, -1, 1))))
    assert tf.quat_between((0, 0, 2.0), (0, 0, 5.0)) == pytest.approx(tf.IDENTITY_QUAT)
    for a in ([1.0, 0, 0], [-3.0, 0, 0], [0, 2.0, 0], [0, 0, -1.0], [0.3, -0.2, 0.9]):
        q = tf.quat_between(a, -np.asarray(a))
        assert q[3] == pytest.approx(0.0, abs=1e-12)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        assert float(np.dot(q[:3], a)) == pytest.approx(0.0, abs=1e-12)  # axis normal to a
        u = np.asarray(a) / np.linalg.norm(a)
        np.testing.assert_allclose(tf.quat_rotate(q, u), -u, atol=1e-12)
    # just short of opposite is still the ordinary branch
    a, b = np.array([1.0, 0, 0]), np.array([-1.0, 1e-5, 0])
    np.testing.assert_allclose(tf.quat_rotate(tf.quat_between(a, b), a), b / np.linalg.norm(b))


def test_quat_from_matrix_is_accurate_when_components_are_tiny_or_zero() -> None:
    """Every mix of zero, tiny, small and large components (both signs, any trace): the
    quaternion comes back to rounding, so no branch divides by a tiny component."""
    rng = np.random.default_rng(12)
    levels = (0.0, 1e-9, 1e-5, 0.3, 1.0)
    for pattern in np.ndindex(5, 5, 5, 5):
        q = np.array([levels[k] for k in pattern]) * rng.choice([-1.0, 1.0], 4)
        if not q.any():
            continue
        q /= np.linalg.norm(q)
        q *= 1.0 if q[3] >= 0 else -1.0
        vec = np.linalg.norm(q[:3])
        axis = q[:3] / vec if vec > 0 else np.array([0.0, 0.0, 1.0])
        R = _rodrigues(axis, 2.0 * math.atan2(vec, q[3]))
        if q[3] > 0:
            np.testing.assert_allclose(tf.quat_from_matrix(R), q, atol=1e-12, err_msg=str(q))
        else:  # a half turn: q and -q are both w >= 0
            _same_rotation(tf.quat_from_matrix(R), q)


def test_quat_from_matrix_normalises_a_rounded_matrix() -> None:
    """A rotation matrix rounded to 6 decimals (as read from a file) still gives a unit
    quaternion, the nearest one to its rotation."""
    for axis, angle in _random_rotations(13, 20):
        R = np.round(_rodrigues(axis, angle), 6)
        q = tf.quat_from_matrix(R)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
        assert abs(abs(float(np.dot(q, _quat(axis, angle)))) - 1.0) < 1e-10
