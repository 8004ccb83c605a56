"""The friction circle of `quasistatic` against hand-worked cases: the regularised Coulomb
law on the slip vector w = (s, u), force = mu N min(|w| / zone, 1) w / |w| (Exudyn's
contact), and a saturated skid turn on level ground solved by hand; f3's split into the
sides' opposite drives (turning) and the rest (terrain)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kinds.rover.quasistatic import QuasiStatic, RoverStatics, friction_circle, turning_power
from sim.kinds.rover.terrain import derive

W = 39.0 * 9.81
MOTOR = 18.0 / 13.0 / 0.15**2  # N s/m


def test_friction_circle_hand_worked() -> None:
    """cap 10 N, zone 0.1 m/s. T 3 at u 0.05: s = 0.03, |w| = 0.058 inside the zone, S = -5.
    T 6 at u 0.3: on the circle S = -8, s = 6 x 0.3 / 8 = 0.225 (so that the force
    10 (0.225, 0.3) / 0.375 is (6, 8)); mirrored signs; at the cap nothing sideways; at
    |w| = zone exactly (T 6, u 0.08) both branches give S = -8."""
    T = np.array([3.0, 6.0, -6.0, 10.0, 6.0])
    u = np.array([0.05, 0.3, -0.3, 0.2, 0.08])
    lat, s = friction_circle(T, u, np.full(5, 10.0), 0.1)
    assert lat == pytest.approx([-5.0, -8.0, 8.0, 0.0, -8.0])
    assert s[:3] == pytest.approx([0.03, 0.225, -0.225])
    assert s[4] == pytest.approx(0.06)
    # the force of the second lies on the circle and along the slip vector
    assert math.hypot(T[1], lat[1]) == pytest.approx(10.0)
    assert lat[1] / T[1] == pytest.approx(-u[1] / s[1])
    S0, s0 = friction_circle(np.array([1.0]), np.array([0.5]), np.zeros(1), 0.1)
    assert S0[0] == 0.0 and s0[0] == 0.0  # a lifted wheel holds nothing


def _level(cfg) -> QuasiStatic:
    n, res = 41, 0.25
    t = derive(np.zeros((n, n)), res, np.zeros((0, 3)), np.zeros(0), 1.0)
    return QuasiStatic(t, RoverStatics.from_config(cfg))


@pytest.mark.parametrize("kappa", [1.0, -1.0])
def test_a_hard_skid_turn_on_level_ground_hand_worked(flat, kappa: float) -> None:
    """kappa 1 / m at 1 m/s: end wheels slip sideways at u = 0.5 m/s, far beyond the zone, so
    their tyres grip mu N / 0.5 (middles mu N / 0.1), each in series with its motor; the
    side's traction splits by those grips, r_e and r_m of it. The ends' forces lie on the
    circle, so the yaw balance reads 0.96 b = 4 x 0.5 sqrt(F^2 - (1.2 b r_e)^2), F = mu W/6:
    b = 2 F / sqrt(0.96^2 + 4 x 1.44 r_e^2), T_end = 1.2 b r_e, T_mid = 1.2 b r_m."""
    st = _level(flat).stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.array([kappa]))
    F = 0.8 * W / 6
    g_e, g_m = (k * MOTOR / (k + MOTOR) for k in (F / 0.5, F / 0.1))
    r_e, r_m = g_e / (2 * g_e + g_m), g_m / (2 * g_e + g_m)
    b = 2 * F / math.sqrt(0.96**2 + 4 * 1.44 * r_e**2)
    sign = math.copysign(1.0, kappa)
    side = -sign * np.array([1, -1, 1, -1, 1, -1])  # turning left the left side brakes
    expect = 1.2 * b * np.array([r_e, r_e, r_m, r_m, r_e, r_e]) * side
    assert st.T[0] == pytest.approx(expect, rel=1e-6)
    lateral = math.sqrt(F**2 - (1.2 * b * r_e) ** 2)
    assert st.S[0] == pytest.approx(sign * lateral * np.array([-1, -1, 0, 0, 1, 1]), rel=1e-6)
    assert np.hypot(st.T[0], st.S[0])[[0, 1, 4, 5]] == pytest.approx(np.full(4, F))


def test_f3_splits_into_the_sides_opposite_drives_and_the_rest() -> None:
    """Drives (left, right per axle) 5 + 2 = 7 on the left, 5 - 2 = 3 on the right with a
    spread of +-1 at the ends: a = (mean left - mean right) / 2 = 2, turning 6 a^2 = 24,
    and the rest's squares 6 x 25 + 4 = 154 add up to the total 178."""
    d = np.array([[8.0, 2.0, 7.0, 3.0, 6.0, 4.0]])
    assert turning_power(d)[0] == pytest.approx(24.0)
    assert float(np.sum(d**2)) - turning_power(d)[0] == pytest.approx(154.0)
    assert turning_power(np.full((1, 6), 3.0))[0] == 0.0
