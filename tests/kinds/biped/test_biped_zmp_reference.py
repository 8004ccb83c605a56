"""The ZMP and support polygons against the point-mass closed form, the line of action of the
reaction, the defining property (no in-plane moment about the ZMP) on tilted planes, and
hand-worked foot placements."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from sim.kinds.biped import spatial as sp
from sim.kinds.biped.zmp import Support, smooth_margins, zmp

G = 9.81


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _rect(x0, x1, y0, y1, z=0.0):
    return np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)


def _point_mass_wrench(m, c, acc, p0):
    """Ground reaction on a point mass m at c accelerating at acc: force m (acc - g) through c,
    expressed as (force, moment about p0)."""
    f = m * (np.asarray(acc, float) - [0, 0, -G])
    return f, np.cross(np.asarray(c, float) - p0, f)


def _flat_support(origin=(0.0, 0.0, 0.0)):
    o = np.asarray(origin, float)
    return Support.from_points(o, np.eye(3), _rect(-0.5, 0.5, -0.4, 0.4) + o)


def test_zmp_of_a_point_mass_is_the_closed_form() -> None:
    """x_zmp = x - z xdd / (zdd + g) (and y alike) for a point mass with random position,
    height and acceleration (both signs), about any reference point, on a raised plane."""
    rng = np.random.default_rng(31)
    for _ in range(30):
        ground = rng.uniform(-0.3, 0.3)
        support = _flat_support((rng.uniform(-1, 1), rng.uniform(-1, 1), ground))
        c = np.array([*rng.uniform(-0.3, 0.3, 2), ground + rng.uniform(0.3, 1.2)])
        acc = np.array([*rng.uniform(-3, 3, 2), rng.uniform(-4, 4)])
        p0 = rng.normal(size=3)
        m = rng.uniform(5, 50)
        f0, n0 = _point_mass_wrench(m, c, acc, p0)
        z = zmp(sp.NP, support, tuple(p0), tuple(f0), tuple(n0))
        h = c[2] - ground
        want = c[:2] - h * acc[:2] / (acc[2] + G)
        np.testing.assert_allclose(np.asarray(z.world, float), [*want, ground], atol=1e-12)
        np.testing.assert_allclose(
            np.asarray(z.local, float), want - support.origin[:2], atol=1e-12
        )
        assert float(z.normal_force) == pytest.approx(m * (acc[2] + G))
        assert float(z.tangential_force) == pytest.approx(m * math.hypot(acc[0], acc[1]))
        np.testing.assert_allclose(np.asarray(z.moment, float), 0.0, atol=1e-10)


def test_zmp_at_rest_is_under_the_centre_of_mass_with_hand_worked_margin() -> None:
    """A static body over a single foot [-0.06, 0.12] x [-0.05, 0.05]: the ZMP is under its
    centre of mass and the margin the distance to the nearest edge."""
    support = Support.from_points(np.zeros(3), np.eye(3), _rect(-0.06, 0.12, -0.05, 0.05))
    for com, margin in (((0.02, -0.01), 0.04), ((0.10, 0.0), 0.02), ((-0.05, 0.03), 0.01)):
        c = np.array([*com, 0.55])
        f0, n0 = _point_mass_wrench(25.0, c, (0, 0, 0), np.array([0.1, 0.2, 0.5]))
        z = zmp(sp.NP, support, (0.1, 0.2, 0.5), tuple(f0), tuple(n0))
        assert z.local == pytest.approx(com)
        assert float(z.margin) == pytest.approx(margin)
    # outside: negative, by the distance past the nearest violated edge
    f0, n0 = _point_mass_wrench(25.0, (0.15, 0.0, 0.5), (0, 0, 0), np.zeros(3))
    assert float(zmp(sp.NP, support, sp.ZERO, tuple(f0), tuple(n0)).margin) == pytest.approx(-0.03)


def test_zmp_on_a_tilted_plane_lies_on_the_line_of_action() -> None:
    """On slopes and turned planes, a point mass's ZMP is where its reaction's line of action
    meets the plane; the normal and tangential forces are the reaction's components."""
    rng = np.random.default_rng(32)
    for _ in range(30):
        rot = _rz(rng.uniform(-3, 3)) @ _ry(rng.uniform(-0.4, 0.4))
        o = rng.normal(size=3) * 0.3
        support = Support.from_points(o, rot, o + _rect(-0.4, 0.4, -0.3, 0.3) @ rot.T)
        normal = rot[:, 2]
        c = o + rot @ [*rng.uniform(-0.2, 0.2, 2), rng.uniform(0.4, 1.0)]
        acc = rng.uniform(-2, 2, 3)
        f0, n0 = _point_mass_wrench(20.0, c, acc, np.zeros(3))
        z = zmp(sp.NP, support, sp.ZERO, tuple(f0), tuple(n0))
        t = -((c - o) @ normal) / (f0 @ normal)
        world = c + t * f0
        np.testing.assert_allclose(np.asarray(z.world, float), world, atol=1e-12)
        np.testing.assert_allclose(np.asarray(z.local, float), ((world - o) @ rot)[:2], atol=1e-12)
        assert float(z.normal_force) == pytest.approx(f0 @ normal)
        tangential = f0 - (f0 @ normal) * normal
        assert float(z.tangential_force) == pytest.approx(np.linalg.norm(tangential))


def test_zmp_of_a_general_wrench_has_no_in_plane_moment() -> None:
    """For random wrenches (with a moment) about a random point, the ZMP lies on the plane,
    the moment about it is along the normal, and moving it back to p0 gives n0 again."""
    rng = np.random.default_rng(33)
    for _ in range(30):
        rot = _rz(rng.uniform(-3, 3)) @ _ry(rng.uniform(-0.3, 0.3))
        o = rng.normal(size=3) * 0.3
        support = Support.from_points(o, rot, o + _rect(-0.4, 0.4, -0.3, 0.3) @ rot.T)
        p0 = rng.normal(size=3)
        f0 = np.array([*rng.uniform(-50, 50, 2), rng.uniform(150, 300)])
        n0 = rng.normal(size=3) * 20
        z = zmp(sp.NP, support, tuple(p0), tuple(f0), tuple(n0))
        world = np.asarray(z.world, float)
        moment = np.asarray(z.moment, float)
        assert (world - o) @ rot[:, 2] == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose((moment @ rot)[:2], 0.0, atol=1e-9)
        np.testing.assert_allclose(moment + np.cross(world - p0, f0), n0, atol=1e-9)


def test_double_support_polygon_hand_worked() -> None:
    """Two feet, the right one 0.16 m ahead: the hull is the hexagon of their outer corners,
    counter-clockwise, and the margins are the distances to its edges."""
    left = _rect(-0.06, 0.12, 0.05, 0.15)
    right = _rect(0.10, 0.28, -0.15, -0.05)
    support = Support.from_points(np.zeros(3), np.eye(3), np.vstack([left, right]))
    want = {(-0.06, 0.15), (-0.06, 0.05), (0.10, -0.15), (0.28, -0.15), (0.28, -0.05), (0.12, 0.15)}
    got = {(round(x, 9), round(y, 9)) for x, y in support.outline}
    assert got == want and len(support.outline) == 6
    x, y = support.outline[:, 0], support.outline[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert area > 0  # counter-clockwise
    np.testing.assert_allclose(np.linalg.norm(support.A, axis=1), 1.0)
    diagonal = math.hypot(0.16, 0.2)
    # (0.05, 0): 0.11 from the heel line, 0.014 / |d| from the inner diagonal edge
    margins = sorted(float(m) for m in smooth_margins(support, (0.05, 0.0)))
    want_m = sorted([0.11, 0.15, 0.23, 0.15, 0.014 / diagonal, 0.038 / diagonal])
    np.testing.assert_allclose(margins, want_m, atol=1e-12)
    f0 = (0.0, 0.0, 200.0)
    n0 = sp.cross((0.05, 0.0, 0.6), f0)
    assert float(zmp(sp.NP, support, sp.ZERO, f0, n0).margin) == pytest.approx(0.014 / diagonal)
    np.testing.assert_allclose(support.world_outline()[:, 2], 0.0)


def test_support_on_a_slope_projects_and_maps_back() -> None:
    """A foot on a 0.2 rad slope: its corners (and points above them) land in the plane's
    coordinates as the foot's rectangle; world_outline gives the corners back."""
    rot = _ry(-0.2)
    o = np.array([0.3, -0.1, 0.05])
    local = _rect(-0.06, 0.12, -0.05, 0.05)
    corners = o + local @ rot.T
    above = corners + 0.07 * rot[:, 2]  # off the plane along its normal: same projection
    support = Support.from_points(o, rot, np.vstack([corners, above]))
    got = {(round(x, 9), round(y, 9)) for x, y in support.outline}
    assert got == {(-0.06, -0.05), (0.12, -0.05), (0.12, 0.05), (-0.06, 0.05)}
    world = support.world_outline()
    assert world.shape == (4, 3)
    for p in world:
        assert np.min(np.linalg.norm(corners - p, axis=1)) < 1e-12
    np.testing.assert_allclose(support.origin, o)
    np.testing.assert_allclose(support.rotation, rot)
    np.testing.assert_allclose(np.sort(support.b), [0.05, 0.05, 0.06, 0.12], atol=1e-12)


def test_zmp_in_casadi_gives_the_numbers() -> None:
    """The same ZMP on CasADi symbols (the smooth minimum over edges included) evaluates to
    the closed form of a point mass."""
    support = Support.from_points(np.zeros(3), np.eye(3), _rect(-0.06, 0.12, -0.05, 0.05))
    a = ca.SX.sym("a", 3)
    c = (0.02, -0.01, 0.55)
    f0 = sp.scale((a[0], a[1], a[2] + G), 25.0)
    n0 = sp.cross(c, f0)
    z = zmp(sp.CA, support, sp.ZERO, f0, n0)
    f = ca.Function("z", [a], [ca.vertcat(*z.local, z.margin, z.normal_force, z.tangential_force)])
    acc = np.array([0.4, -0.3, 1.0])
    got = np.asarray(f(acc), float).ravel()
    x = 0.02 - 0.55 * 0.4 / (1.0 + G)
    y = -0.01 + 0.55 * 0.3 / (1.0 + G)
    margin = min(0.12 - x, x + 0.06, 0.05 - y, y + 0.05)
    want = [x, y, margin, 25 * (1.0 + G), 25 * 0.5]
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_margins_off_the_midline_of_an_asymmetric_polygon() -> None:
    """The hexagon of two feet at a point off both axes: each edge's distance by hand (the
    inner diagonal edges are 0.16 by 0.2), the margin their least."""
    left = _rect(-0.06, 0.12, 0.05, 0.15)
    right = _rect(0.10, 0.28, -0.15, -0.05)
    support = Support.from_points(np.zeros(3), np.eye(3), np.vstack([left, right]))
    d = math.hypot(0.16, 0.2)
    x, y = 0.05, 0.04
    # inner diagonal through (-0.06, 0.05) and (0.10, -0.15); outer through (0.28, -0.05)
    inner = (0.2 * (x + 0.06) + 0.16 * (y - 0.05)) / d
    outer = -(0.2 * (x - 0.28) + 0.16 * (y + 0.05)) / d
    want = sorted([x + 0.06, 0.15 - y, 0.28 - x, y + 0.15, inner, outer])
    np.testing.assert_allclose(sorted(smooth_margins(support, (x, y))), want, atol=1e-12)
    f0 = (0.0, 0.0, 150.0)
    z = zmp(sp.NP, support, sp.ZERO, f0, sp.cross((x, y, 0.7), f0))
    assert float(z.margin) == pytest.approx(min(want))


def test_support_from_integer_points_is_float() -> None:
    """Integer grid points, origin and rotation give the same float polygon as floats."""
    pts = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0], [1, 0, 0]])
    support = Support.from_points(np.array([1, 0, 0]), np.eye(3, dtype=int), pts)
    for arr in (support.origin, support.rotation, support.outline, support.A, support.b):
        assert arr.dtype == np.float64
    got = {(float(a), float(b)) for a, b in support.outline}
    assert got == {(-1.0, 0.0), (1.0, 0.0), (1.0, 1.0), (-1.0, 1.0)}
