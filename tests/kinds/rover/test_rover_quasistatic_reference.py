"""The quasi-static 6-wheel model against hand-worked statics (tilted planes, a raised hub, a
lifted wheel, turning on level ground) and closed-form wheel speeds.

The formulas these tests assume are the model's as it stands (see `quasistatic`'s docstring):
with the body-frame wheel offsets (x_i, y_i) (x = 0.5, 0, -0.5 m per axle, y = +-0.4 m) and the
hub plane z = c0 + c1 x + c2 y, q = sqrt(1 + c1^2 + c2^2),

- G_n = m g / q, G_x = m g c1 / sqrt(1 + c1^2), G_y = m g c2 / q;
- on a plane N_i = G_n / 6 - G_x cg x_i / sum x^2 - G_y cg y_i / sum y^2 (sum x^2 = 1.0 m^2,
  sum y^2 = 0.96 m^2): lever arms are the horizontal body-frame offsets (an exact rigid-body
  balance with in-plane arms would scale the moment terms by cos(pitch));
- T_i = G_x / (wheels on the ground) plus the turning term -b y_i with b = M / sum y^2,
  M = mu sum N_i x_i sat(kappa v x_i / zone);
- wheel speeds (1 - kappa y_i) sqrt(1 + s_i^2), s_i the slope along the heading.

The default rover: m = 30 + 6 x 1.5 = 39 kg, cg = 0.15 + 30 x 0.25 / 39 m, mu = 0.8,
C_rr = 0.01, zone = 0.1 m/s, v = 1 m/s, leg spring 1500 N/m in series with 1e5 N/m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kinds.rover.quasistatic import (
    QuasiStatic,
    RoverStatics,
    _friction_limited,
    wheel_ratio,
)
from sim.kinds.rover.terrain import derive

MASS = 39.0
W = MASS * 9.81
CG = 0.15 + 30.0 * 0.25 / 39.0
X = np.array([0.5, 0.5, 0.0, 0.0, -0.5, -0.5])
Y = np.array([0.4, -0.4, 0.4, -0.4, 0.4, -0.4])
K_SPRING = 1500.0 * 1e5 / (1500.0 + 1e5)


def _plane(cfg, gx: float, gy: float, res: float = 0.25, n: int = 41) -> QuasiStatic:
    xs = np.arange(n) * res
    Xg, Yg = np.meshgrid(xs, xs)
    z = 0.3 + gx * Xg + gy * Yg
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    return QuasiStatic(t, RoverStatics.from_config(cfg))


MOTOR = 18.0 / 13.0 / 0.15**2  # N s/m: max torque / max speed / r^2


def _shares(N: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
    """Each wheel's part of its side's traction: its tyre (mu N / max(zone, |u|)) in series
    with its motor, over the side's sum."""
    u = np.zeros(6) if u is None else u
    k = 0.8 * N / np.maximum(0.1, np.abs(u))
    g = k * MOTOR / (k + MOTOR)
    side = np.where(Y > 0, g[0::2].sum(), g[1::2].sum())
    return g / side


def _plane_loads(c1: float, c2: float) -> np.ndarray:
    """Hand-worked loads on a plane with hub-plane slopes c1 (along), c2 (across)."""
    q = math.sqrt(1 + c1**2 + c2**2)
    gn, gx, gy = W / q, W * c1 / math.sqrt(1 + c1**2), W * c2 / q
    return gn / 6 - gx * CG * X / 1.0 - gy * CG * Y / 0.96


def test_statics_from_the_default_config(flat) -> None:
    """The model's constants are the hand-computed ones of the default rover."""
    s = RoverStatics.from_config(flat)
    assert s.mass == pytest.approx(MASS) and s.cg == pytest.approx(CG)
    assert s.k == pytest.approx(K_SPRING) and s.radius == 0.15
    assert (s.mu, s.crr, s.zone, s.speed) == (0.8, 0.01, 0.1, 1.0)
    # M_R g_m^2 r^2 / K_t^2 = 0.5 (1/60)^2 0.15^2 / 0.03^2
    assert s.power_coeff == pytest.approx(0.5 / 3600 * 0.0225 / 0.0009)
    assert np.array_equal(s.wheel_xy, np.column_stack([X, Y]))


def test_statics_follow_the_config_numbers(flat) -> None:
    """Changed masses, springs and motor data change the constants as the formulas say."""
    from tests.kinds.rover.rover_cases import FLAT, rover

    over = {
        "rover.mass": "20",
        "rover.wheel_mass": "2",
        "rover.hub_depth": "0.4",
        "rover.suspension.stiffness": "3000",
        "sim.contact_stiffness": "6000",
        "rover.motor.resistance": "2",
        "rover.motor.gear_ratio": "0.1",
        "rover.motor.torque_constant": "0.5",
        "sim.step": "2e-4",
    }
    s = RoverStatics.from_config(rover(FLAT, **over))
    assert s.mass == pytest.approx(20 + 6 * 3.0)
    assert s.cg == pytest.approx(0.15 + 20 * 0.4 / 38)
    assert s.k == pytest.approx(2000.0)
    assert s.power_coeff == pytest.approx(2 * 0.01 * 0.0225 / 0.25)


def test_wheel_positions_for_a_heading_north(flat) -> None:
    """Heading north the left wheels lie west: contact = xy + x e + y (-e_y, e_x)."""
    m = _plane(flat, 0.0, 0.0)
    wp = m.wheels(np.array([[5.0, 6.0]]), np.array([[0.0, 1.0]]))[0]
    assert wp == pytest.approx(np.column_stack([5.0 - Y, 6.0 + X]))
    c, s = math.cos(2.0), math.sin(2.0)
    wp = m.wheels(np.array([[1.0, 2.0]]), np.array([[c, s]]))[0]
    assert wp == pytest.approx(np.column_stack([1 + X * c - Y * s, 2 + X * s + Y * c]))


def test_tilted_plane_at_random_headings_matches_the_closed_form(flat) -> None:
    """Sum N = m g cos(theta); loads by the plane's moment balance; tractions equal and
    adding up to m g sin(pitch); hubs one radius off along the normal; tilt, pitch, roll."""
    rng = np.random.default_rng(7)
    for _ in range(6):
        gx, gy = rng.uniform(-0.3, 0.3, 2)
        m = _plane(flat, gx, gy)
        psi = rng.uniform(-math.pi, math.pi)
        e = np.array([[math.cos(psi), math.sin(psi)]])
        xy = rng.uniform(4.0, 6.0, (1, 2))
        st = m.stance(xy, e, np.zeros(1))
        c1 = gx * e[0, 0] + gy * e[0, 1]
        c2 = -gx * e[0, 1] + gy * e[0, 0]
        theta = math.atan(math.hypot(gx, gy))
        assert st.N[0].sum() == pytest.approx(W * math.cos(theta), rel=1e-9)
        assert st.N[0] == pytest.approx(_plane_loads(c1, c2), rel=1e-9, abs=1e-9)
        loads = _plane_loads(c1, c2)
        pull = W * math.sin(math.atan(c1))
        assert st.T[0] == pytest.approx(pull / 2 * _shares(loads), abs=1e-9)
        assert st.drive[0] == pytest.approx(st.T[0] + 0.01 * st.N[0], abs=1e-12)
        assert st.power[0] == pytest.approx(float(np.sum(st.drive[0] ** 2)))
        assert st.tilt[0] == pytest.approx(theta) and st.pitch[0] == pytest.approx(math.atan(c1))
        assert st.roll[0] == pytest.approx(math.atan(c2))
        wp = m.wheels(xy, e)[0]
        h = 0.3 + gx * wp[:, 0] + gy * wp[:, 1]
        assert st.hub_z[0] == pytest.approx(h + 0.15 / math.cos(theta))
        assert st.rolling[0] == pytest.approx(np.full(6, math.sqrt(1 + c1**2)))
        assert not st.lifted.any()


def test_climb_straight_up_a_slope_hand_worked(flat) -> None:
    """A 0.2 rad climb heading east: per-wheel loads and the front wheels' traction ratio."""
    m = _plane(flat, math.tan(0.2), 0.0)
    st = m.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    gn, gx = W * math.cos(0.2), W * math.sin(0.2)
    front = gn / 6 - gx * CG * 0.5
    rear = gn / 6 + gx * CG * 0.5
    assert st.N[0] == pytest.approx([front, front, gn / 6, gn / 6, rear, rear], rel=1e-9)
    assert st.T[0].sum() == pytest.approx(gx, rel=1e-9)
    share = _shares(st.N[0])
    assert share[0] < 1 / 3 < share[4]  # the loaded rear grips more, the light front less
    assert float(np.max(st.T[0] / st.N[0])) == pytest.approx(gx / 2 * share[0] / front)


def test_side_slope_hand_worked(flat) -> None:
    """A side slope rising to the left: the left wheels carry G_y cg 0.4 / 0.96 less."""
    a = math.tan(0.15)
    m = _plane(flat, 0.0, a)
    st = m.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    q = math.sqrt(1 + a * a)
    shift = W * a / q * CG * 0.4 / 0.96
    left, right = W / q / 6 - shift, W / q / 6 + shift
    assert st.N[0] == pytest.approx([left, right] * 3, rel=1e-9)
    assert st.T[0] == pytest.approx(np.zeros(6), abs=1e-9)
    assert st.rolling[0] == pytest.approx(np.ones(6))  # no slope along the heading


@pytest.mark.parametrize("d", [0.004, -0.1125])
def test_one_raised_hub_loads_its_spring_by_the_fit_residual(flat, d: float) -> None:
    """A flat plateau of height d under the front-left wheel: the hub plane is the least
    squares fit, the wheel's spring takes k d (1 - H_00), H the fit's hat matrix
    (H_ij = 1/6 + x_i x_j / 1.0 + y_i y_j / 0.96), and the plane's tilt moves the rest. A pit
    leaving that wheel 0.55 N still counts it on the ground."""
    res, n = 0.05, 201
    xs = np.arange(n) * res
    z = np.full((n, n), 0.1)
    i, j = round(5.5 / res), round(5.4 / res)  # the front-left contact heading east
    z[j - 2 : j + 3, i - 2 : i + 3] += d
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    assert xs[i] == pytest.approx(5.5)
    m = QuasiStatic(t, RoverStatics.from_config(flat))
    st = m.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    H0 = 1 / 6 + X * 0.5 / 1.0 + Y * 0.4 / 0.96
    resid = d * (np.eye(6)[0] - H0)
    assert resid[0] == pytest.approx(d * 5 / 12)
    c1, c2 = d * 0.5 / 1.0, d * 0.4 / 0.96
    expect = _plane_loads(c1, c2) + K_SPRING * resid
    assert st.N[0] == pytest.approx(expect, rel=1e-9)
    assert st.pitch[0] == pytest.approx(math.atan(c1)) and st.roll[0] == pytest.approx(
        math.atan(c2)
    )
    assert st.hub_z[0] == pytest.approx(0.25 + d * np.eye(6)[0])
    assert not st.lifted.any() and st.N[0].min() > 0.5


def test_a_lifted_wheel_leaves_five_that_balance_the_load(flat) -> None:
    """A deep pit under the front-left wheel: it lifts off (N = 0, T = 0); the other five carry
    G_n, balance the moments, fit the hub plane through their own hubs, and share G_x."""
    res, n, d = 0.05, 201, 0.15
    z = np.full((n, n), 0.1) + 0.1 * np.arange(n)[None, :] * res  # climbing east, slope 0.1
    i, j = round(5.5 / res), round(5.4 / res)
    z[j - 2 : j + 3, i - 2 : i + 3] -= d
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    m = QuasiStatic(t, RoverStatics.from_config(flat))
    st = m.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    assert st.lifted[0].tolist() == [True] + [False] * 5
    assert st.N[0, 0] == 0.0 and st.T[0, 0] == 0.0 and np.all(st.N[0, 1:] > 0)
    hub = st.hub_z[0]
    A = np.column_stack([np.ones(5), X[1:], Y[1:]])
    c = np.linalg.lstsq(A, hub[1:], rcond=None)[0]
    assert st.pitch[0] == pytest.approx(math.atan(c[1]), abs=1e-9)
    assert st.roll[0] == pytest.approx(math.atan(c[2]), abs=1e-9)
    q = math.sqrt(1 + c[1] ** 2 + c[2] ** 2)
    gx, gy = W * c[1] / math.sqrt(1 + c[1] ** 2), W * c[2] / q
    assert st.N[0].sum() == pytest.approx(W / q, rel=1e-6)
    assert float(st.N[0] @ X) == pytest.approx(-gx * CG, rel=1e-6)
    assert float(st.N[0] @ Y) == pytest.approx(-gy * CG, rel=1e-6, abs=1e-6)
    # the sides' shares: the left's two wheels on the ground carry 2/5 of G_x, the right 3/5
    g = _shares(np.where(np.arange(6) == 0, 1e-30, st.N[0]))
    side = np.where(Y > 0, 2 * gx / 5, 3 * gx / 5)
    assert st.T[0, 1:] == pytest.approx((side * g)[1:], rel=1e-6)


def test_two_diagonal_wheels_lifted_leave_four_equal_loads(flat) -> None:
    """Pits under the front-left wheel (deep enough to lift its diagonal too) on level
    ground: the four left carry W / 4 each, by symmetry."""
    res, n = 0.05, 201
    z = np.full((n, n), 0.1)
    i, j = round(5.5 / res), round(5.4 / res)
    z[j - 2 : j + 3, i - 2 : i + 3] -= 0.2
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    m = QuasiStatic(t, RoverStatics.from_config(flat))
    st = m.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    assert st.lifted[0].tolist() == [True, False, False, False, False, True]
    assert st.N[0] == pytest.approx([0.0, W / 4, W / 4, W / 4, W / 4, 0.0], rel=1e-6)
    assert st.tilt[0] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("kappa", [0.1, -0.1, 0.03])
def test_turning_on_level_ground_hand_worked(flat, kappa: float) -> None:
    """Unsaturated scrub (|kappa v x / zone| < 1): M = mu (W/6) kappa v sum x^2 / zone, the
    sides push -+ 0.4 M / 0.96, loads stay W/6, wheel speeds 1 - kappa y."""
    m = _plane(flat, 0.0, 0.0)
    st = m.stance(np.array([[5.0, 5.0]]), np.array([[0.0, -1.0]]), np.array([kappa]))
    M = 0.8 * W / 6 * kappa * 1.0 * 1.0 / 0.1
    b = M / 0.96
    assert st.N[0] == pytest.approx(np.full(6, W / 6))
    assert st.T[0] == pytest.approx(-b * Y, abs=1e-9)
    assert st.rolling[0] == pytest.approx(1 - kappa * Y)
    # equal drives within a side: equal droop, equal rim speeds, ratio 1
    assert wheel_ratio(st.omega)[0] == pytest.approx(1.0)
    droop = (-b * Y + 0.01 * W / 6) / MOTOR  # m/s of rim speed each motor loses
    slip = -b * Y * 0.1 / (0.8 * W / 6)  # the tyre's, T zone / (mu N)
    assert st.omega[0] == pytest.approx(1 - kappa * Y + slip)
    assert droop[0] != 0
    assert st.drive[0] == pytest.approx(-b * Y + 0.01 * W / 6)


def test_many_turns_at_once_each_hand_worked(flat) -> None:
    """Several poses in one call, turning both ways at twice the cruise speed (scrub slip
    kappa v x / zone with v = 2 m/s): each row its own closed form."""
    from tests.kinds.rover.rover_cases import FLAT, rover

    fast = rover(FLAT, **{"rover.speed": "2", "rover.max_wheel_speed": "20"})
    m = _plane(fast, 0.0, 0.0)
    kappa = np.array([0.05, -0.02, 0.0, 0.06])  # |slip vector| within the zone
    e = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.6, -0.8]])
    st = m.stance(np.full((4, 2), 5.0), e, kappa)
    b = 0.8 * W / 6 * kappa * 2.0 * 1.0 / 0.1 / 0.96
    traction = st.T
    assert traction == pytest.approx(-b[:, None] * Y[None], abs=1e-9)
    assert st.rolling == pytest.approx(1 - kappa[:, None] * Y[None])


def test_turning_with_a_wheel_lifted_recentres_the_side_tractions(flat) -> None:
    """Front-left wheel lifted while turning on a climb: the five on the ground still add up
    to G_x (the turning term recentred), none exceeds mu N, the right side drives harder."""
    res, n = 0.05, 201
    z = np.full((n, n), 0.1) + 0.1 * np.arange(n)[None, :] * res
    i, j = round(5.5 / res), round(5.4 / res)
    z[j - 2 : j + 3, i - 2 : i + 3] -= 0.15
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    m = QuasiStatic(t, RoverStatics.from_config(flat))
    xy, e = np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]])
    straight = m.stance(xy, e, np.zeros(1))
    st = m.stance(xy, e, np.array([0.05]))
    assert st.N[0] == pytest.approx(straight.N[0])
    gx = straight.T[0].sum()
    assert st.T[0].sum() == pytest.approx(gx, rel=1e-9) and st.T[0, 0] == 0.0
    N = st.N[0]
    assert np.all(np.abs(st.T[0]) <= 0.8 * N + 1e-12)
    assert st.T[0, 1::2].sum() > st.T[0, 0::2].sum()  # turning left: the right side drives
    # the yaw moment of the tractions balances the scrub's (every wheel unsaturated here)
    assert float(-Y @ st.T[0]) == pytest.approx(float(-X @ st.S[0]), rel=1e-6)
    u = 0.05 * X
    assert st.S[0, 1:] == pytest.approx(-0.8 * N[1:] * u[1:] / 0.1, rel=1e-9)
    # with a second pose, on the plain climb, in the same call: each row alone
    both = m.stance(np.array([[5.0, 5.0], [7.0, 7.0]]), np.vstack([e, e]), np.full(2, 0.05))
    assert both.T[0] == pytest.approx(st.T[0])
    N1 = _plane_loads(0.1, 0.0)
    assert both.N[1] == pytest.approx(N1, rel=1e-9)
    b1 = 0.8 * float(np.sum(N1 * X * u / 0.1)) / 0.96
    side = 3 * (W * 0.1 / math.sqrt(1.01) / 6 - b1 * Y)
    assert both.T[1] == pytest.approx(side * _shares(N1), rel=1e-9)


def test_wheel_speeds_follow_the_slope_at_each_wheel(flat) -> None:
    """On a ridge z = a |x - 5| heading north the wheels see no slope along the heading;
    heading east the end axles see +-a (speeds sqrt(1 + a^2) (1 - kappa y)), the middle axle
    on the crest none (the central difference there is 0)."""
    res, n, a = 0.25, 41, 0.3
    xs = np.arange(n) * res
    Xg, _ = np.meshgrid(xs, xs)
    z = a * np.abs(Xg - 5.0)
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    m = QuasiStatic(t, RoverStatics.from_config(flat))
    st = m.stance(np.array([[5.0, 5.0]] * 2), np.array([[0.0, 1.0], [1.0, 0.0]]), np.full(2, 0.2))
    assert st.rolling[0] == pytest.approx(1 - 0.2 * Y)  # along the ridge: level
    rise = np.sqrt(1 + np.array([a, a, 0, 0, a, a]) ** 2)
    assert st.rolling[1] == pytest.approx((1 - 0.2 * Y) * rise)


def test_wheel_ratio_hand_worked() -> None:
    """rho^2 = ((w3/w1)^2 + (w5/w1)^2) / ((w4/w2)^2 + (w6/w2)^2), symmetrised, |w|, floor."""
    w = np.array(
        [
            [1.0, 1.0, 2.0, 1.0, 1.0, 1.0],
            [1.0, 1.0, 1.0, 2.0, 1.0, 1.0],
            [2.0, 1.0, 2.0, 3.0, -2.0, 1.0],
            [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            [1.0, 1.0, 1.0, 1.0, 1.0, 2.0],
        ]
    )
    expect = [math.sqrt(2.5), math.sqrt(2.5), math.sqrt(5.0), 1.0, math.sqrt(2.5)]
    assert wheel_ratio(w) == pytest.approx(expect)
    assert wheel_ratio(np.array([1.0, 1.0, 0.0, 1.0, 0.0, 1.0])) == pytest.approx(
        1.0 / math.sqrt(2e-18 / 2.0)
    )


def test_friction_limit_hands_the_excess_to_wheels_with_grip() -> None:
    """Hand-worked passes: a wheel over its cap gives the cap, the rest is shared equally by
    the wheels still under theirs (not by lifted ones); signs kept."""
    cap = np.array([[5.0, 5.0, 100.0, 100.0, 100.0, 100.0]])
    on = np.ones((1, 6))
    T = _friction_limited(np.array([[10.0, 1, 1, 1, 1, 1]]), cap, on)
    assert T[0] == pytest.approx([5.0, 2, 2, 2, 2, 2])
    T = _friction_limited(np.array([[10.0, 4.5, 1, 1, 1, 1]]), cap, on)
    assert T[0] == pytest.approx([5.0, 5.0, 2.125, 2.125, 2.125, 2.125])
    T = _friction_limited(-np.array([[10.0, 1, 1, 1, 1, 1]]), cap, on)
    assert T[0] == pytest.approx(-np.array([5.0, 2, 2, 2, 2, 2]))
    cap2 = np.array([[5.0, 100.0, 100.0, 100.0, 100.0, 0.0]])
    on2 = np.array([[1.0, 1, 1, 1, 1, 0]])
    T = _friction_limited(np.array([[9.0, 1, 1, 1, 1, 0]]), cap2, on2)
    assert T[0] == pytest.approx([5.0, 2, 2, 2, 2, 0])
    T = _friction_limited(np.array([[3.0, 1, 1, 1, 1, 0]]), cap2, on2)
    assert T[0] == pytest.approx([3.0, 1, 1, 1, 1, 0])
    one_free = np.array([[5.0, 5, 5, 5, 5, 100]])
    T = _friction_limited(np.array([[10.0, 10, 10, 10, 10, 1]]), one_free, on)
    assert T[0] == pytest.approx([5.0, 5, 5, 5, 5, 26])


def test_friction_limit_runs_two_passes_then_clips_rows_apart() -> None:
    """Hand-worked: a wheel filled to just over its cap by the second pass is clipped there
    (two passes only, so 0.025 N goes missing), either sign; rows are settled separately."""
    cap = np.array([[5.0, 5.0, 2.1, 100.0, 100.0, 100.0], [100.0] * 6])
    T0 = np.array([[10.0, 4.5, 1.0, 1.0, 1.0, 1.0], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]])
    want = np.array([[5.0, 5.0, 2.1, 2.125, 2.125, 2.125], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]])
    on = np.ones((2, 6))
    assert _friction_limited(T0, cap, on) == pytest.approx(want)
    assert _friction_limited(-T0, cap, on) == pytest.approx(-want)


def _random_stances(flat, amplitude: float):
    from scipy import ndimage

    rng = np.random.default_rng(11)
    n, res = 61, 0.2
    z = ndimage.gaussian_filter(rng.standard_normal((n, n)), 3.0) * amplitude
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    m = QuasiStatic(t, RoverStatics.from_config(flat))
    P = 200
    xy = rng.uniform(2.0, 10.0, (P, 2))
    psi = rng.uniform(-math.pi, math.pi, P)
    e = np.column_stack([np.cos(psi), np.sin(psi)])
    return m.stance(xy, e, rng.uniform(-0.5, 0.5, P))


def _balanced(st) -> np.ndarray:
    """Per stance: N carries G_n and balances the moments (the model's three equations)."""
    c1, c2 = np.tan(st.pitch), np.tan(st.roll)
    q = np.sqrt(1 + c1**2 + c2**2)
    gx, gy = W * c1 / np.sqrt(1 + c1**2), W * c2 / q
    tol = 1e-6 * W
    return (
        (np.abs(st.N.sum(axis=1) - W / q) < tol)
        & (np.abs(st.N @ X + gx * CG) < tol)
        & (np.abs(st.N @ Y + gy * CG) < tol)
    )


def test_many_poses_at_once_on_random_terrain_keep_the_balance(flat) -> None:
    """Random heights, headings and curvatures: a stance whose unloaded wheels are all marked
    lifted carries G_n and balances the moments; |T_i| <= mu N_i everywhere."""
    st = _random_stances(flat, 2.0)
    marked = np.all((st.N == 0) == st.lifted, axis=1)
    assert marked.sum() > 150 and st.lifted[marked].any()
    standing = marked & ((~st.lifted).sum(axis=1) >= 3)
    assert np.all(_balanced(st)[standing])
    assert np.all(np.abs(st.T) <= 0.8 * st.N + 1e-9)
    assert np.all(st.N[st.lifted] == 0) and np.all(st.N >= 0)
    assert np.all(st.T[st.lifted] == 0)


def test_a_second_lift_off_keeps_the_balance(flat) -> None:
    """When the re-solve without the lifted wheels makes another wheel's N negative, that
    wheel lifts too and the balance is solved again: every unloaded wheel is marked lifted,
    and every stance on three wheels or more carries G_n and balances the moments."""
    st = _random_stances(flat, 2.0)
    assert np.all((st.N == 0) == st.lifted)
    standing = (~st.lifted).sum(axis=1) >= 3
    assert standing.sum() > 190 and (st.lifted.sum(axis=1) >= 2).any()
    assert np.all(_balanced(st)[standing])
