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


def skid_on_level_ground(kappa: float, v: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Tractions and lateral forces (6,) of the default rover turning at kappa on level
    ground, by hand. Loads W / 6, F = mu W / 6; the ends slip sideways at u = kappa v 0.5.
    Each tyre grips k = F / max(zone, |w|) in series with its motor (c = k MOTOR / (k +
    MOTOR)); the side's traction 3 b 0.4 splits by those, r_e, r_m. The ends' forces: on the
    circle when |w| > zone, 0.96 b = 4 x 0.5 sqrt(F^2 - (1.2 b r_e)^2), so b = 2 F /
    sqrt(0.96^2 + 5.76 r_e^2); else S = -F u / zone, 0.96 b = 2 F |u| / zone. |w| is taken
    from the lateral slip first, then once more with the tyres' slip for those tractions
    (s = T zone / F inside the zone, T |u| / sqrt(F^2 - T^2) on the circle)."""
    F, u = 0.8 * W / 6, abs(kappa) * v * 0.5
    w_e, w_m = u, 0.0
    for _ in range(2):
        g_e, g_m = (F / max(0.1, w) * MOTOR / (F / max(0.1, w) + MOTOR) for w in (w_e, w_m))
        r_e, r_m = g_e / (2 * g_e + g_m), g_m / (2 * g_e + g_m)
        b = 2 * F * u / 0.1 / 0.96  # inside the zone
        if math.hypot(1.2 * b * r_e * 0.1 / F, u) > 0.1:
            b = 2 * F / math.sqrt(0.96**2 + 5.76 * r_e**2)
        T_e, T_m = 1.2 * b * r_e, 1.2 * b * r_m
        inside = math.hypot(T_e * 0.1 / F, u) <= 0.1
        s_e = T_e * 0.1 / F if inside else T_e * u / math.sqrt(F**2 - T_e**2)
        w_e, w_m = math.hypot(s_e, u), T_m * 0.1 / F
    sign = math.copysign(1.0, kappa)
    side = -sign * np.array([1, -1, 1, -1, 1, -1])  # turning left the left side brakes
    T = np.array([T_e, T_e, T_m, T_m, T_e, T_e]) * side
    S_e = F * u / 0.1 if inside else math.sqrt(F**2 - T_e**2)
    return T, sign * S_e * np.array([-1, -1, 0, 0, 1, 1])


@pytest.mark.parametrize("kappa", [1.0, -1.0, 1.0 / 6.0, 0.05])
def test_skid_turns_on_level_ground_hand_worked(flat, kappa: float) -> None:
    """Hard (1 / m: the ends 0.5 m/s sideways, far beyond the zone), on a 6 m circle (the
    ends inside the zone sideways, beyond it with the tyres' slip added) and gentle turns:
    tractions and lateral forces as `skid_on_level_ground` works them; the ends' forces
    on the circle where saturated."""
    st = _level(flat).stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.array([kappa]))
    T, S = skid_on_level_ground(kappa)
    assert st.T[0] == pytest.approx(T, rel=1e-6)
    assert st.S[0] == pytest.approx(S, rel=1e-6, abs=1e-9)
    if abs(kappa) >= 1 / 6:
        assert np.hypot(st.T[0], st.S[0])[[0, 1, 4, 5]] == pytest.approx(np.full(4, 0.8 * W / 6))


def test_f3_splits_into_the_sides_opposite_drives_and_the_rest() -> None:
    """Drives (left, right per axle) 5 + 2 = 7 on the left, 5 - 2 = 3 on the right with a
    spread of +-1 at the ends: a = (mean left - mean right) / 2 = 2, turning 6 a^2 = 24,
    and the rest's squares 6 x 25 + 4 = 154 add up to the total 178."""
    d = np.array([[8.0, 2.0, 7.0, 3.0, 6.0, 4.0]])
    assert turning_power(d)[0] == pytest.approx(24.0)
    assert float(np.sum(d**2)) - turning_power(d)[0] == pytest.approx(154.0)
    assert turning_power(np.full((1, 6), 3.0))[0] == 0.0
