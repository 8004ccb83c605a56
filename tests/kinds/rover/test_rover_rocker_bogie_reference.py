"""The rocker-bogie (`rover.suspension: rocker_bogie`) against hand-worked statics.

Geometry of the default rover: wheels at x = 0.5, 0, -0.5 m (front, middle, rear), y = +-0.4 m;
the bogie pivot halfway between the middle and rear wheels (x_b = -0.25 m), the rocker pivot
where a level rover's loads come out equal (x_p = (x_f + 2 x_b) / 3 = 0); pivots at the hubs'
height, so a wheel's traction T acts one radius r = 0.15 m below them.

Per side, on a plane pitched by c1 = tan(theta) (no roll, so both sides alike):

- the whole rover: N_f + N_m + N_r = G_n / 2 and, about the body's y axis at the ground,
  (N_f - N_r) x 0.5 x 2 = -G_x cg, so N_f - N_r = -G_x cg;
- the bogie about its pivot: 0.25 (N_r - N_m) = r (T_m + T_r) (the tractions below the pivot
  tip it nose up, the rear wheel carries more);

so N_r = (G_n / 2 + G_x cg + 4 r (T_m + T_r)) / 3, N_m = N_r - 4 r (T_m + T_r),
N_f = N_r - G_x cg. On a plane rolled by c2 = tan(phi) with no traction, the differential
(the two rockers' moments equal) and the bogies share each side's load equally:
N = (G_n -+ G_y cg / 0.4) / 6 on the left and the right.
G_n = m g / q, G_x = m g c1 / sqrt(1 + c1^2), G_y = m g c2 / q (q = sqrt(1 + c1^2 + c2^2)),
m = 39 kg, cg = 0.15 + 30 x 0.25 / 39 m (as the rigid model's).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kinds.rover.exudyn_model import RoverWorld
from sim.kinds.rover.quasistatic import QuasiStatic, RoverStatics
from sim.kinds.rover.terrain import derive
from tests.kinds.rover.rover_cases import FLAT, rover

MASS = 39.0
W = MASS * 9.81
CG = 0.15 + 30.0 * 0.25 / 39.0
R = 0.15


def _plane(gx: float, gy: float, n: int = 41, res: float = 0.25):
    xs = np.arange(n) * res
    Xg, Yg = np.meshgrid(xs, xs)
    return derive(0.3 + gx * Xg + gy * Yg, res, np.zeros((0, 3)), np.zeros(0), 1.0)


@pytest.fixture
def rocker():
    return rover(FLAT, **{"rover.suspension": "rocker_bogie"})


def _pitch_closed_form(c1: float, T: np.ndarray) -> np.ndarray:
    q = math.sqrt(1.0 + c1 * c1)
    Gn, Gx = W / q, W * c1 / q
    N = np.zeros(6)
    for side in (0, 1):
        tb = T[2 + side] + T[4 + side]
        nr = (Gn / 2 + Gx * CG + 4 * R * tb) / 3
        N[4 + side] = nr
        N[2 + side] = nr - 4 * R * tb
        N[side] = nr - Gx * CG
    return N


@pytest.mark.parametrize("grade", [0.1, 0.25])
def test_loads_on_a_pitched_plane_hand_worked(rocker, grade: float) -> None:
    qs = QuasiStatic(_plane(grade, 0.0), RoverStatics.from_config(rocker))
    st = qs.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    assert st.pitch[0] == pytest.approx(math.atan(grade), abs=1e-9)
    assert st.T[0].sum() == pytest.approx(W * grade / math.sqrt(1 + grade**2), rel=1e-9)
    np.testing.assert_allclose(st.N[0], _pitch_closed_form(grade, st.T[0]), rtol=1e-9)
    # climbing loads the rear: rear > middle (the bogie), rear > front (the whole rover)
    assert st.N[0, 4] > st.N[0, 2] and st.N[0, 4] > st.N[0, 0]


def test_loads_on_a_rolled_plane_hand_worked(rocker) -> None:
    c2 = 0.15
    qs = QuasiStatic(_plane(0.0, c2), RoverStatics.from_config(rocker))
    st = qs.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    q = math.sqrt(1 + c2 * c2)
    Gn, Gy = W / q, W * c2 / q
    left, right = (Gn - Gy * CG / 0.4) / 6, (Gn + Gy * CG / 0.4) / 6
    np.testing.assert_allclose(st.N[0], [left, right] * 3, rtol=1e-9)
    assert st.roll[0] == pytest.approx(math.atan(c2), abs=1e-9)


def test_a_bump_under_one_wheel_barely_moves_the_loads(rocker, flat) -> None:
    """Statically determinate: a 6 cm bump under the middle left wheel only tilts the
    chassis a little (loads within 6 % of a sixth), where the rigid chassis' springs put
    most of the rover on it."""
    z = np.full((41, 41), 0.3)
    z[21:23, 19:22] += 0.06  # under (5, 5.4): the middle left wheel heading +x from (5, 5)
    t = derive(z, 0.25, np.zeros((0, 3)), np.zeros(0), 1.0)
    pose = (np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    rb = QuasiStatic(t, RoverStatics.from_config(rocker)).stance(*pose)
    rigid = QuasiStatic(t, RoverStatics.from_config(flat)).stance(*pose)
    assert np.all(np.abs(rb.N[0] / (W / 6) - 1.0) < 0.06), rb.N[0]
    assert rigid.N[0, 2] > 1.3 * W / 6, rigid.N[0]


def test_a_bump_tilts_the_chassis_as_the_linkage_says(rocker) -> None:
    """A plateau delta = 0.06 m high under the middle left wheel (a 0.125 m grid, the wheel
    on a grid point, the slope zero there): the left bogie's pivot (halfway to the rear
    wheel) rises delta / 2, the left rocker (front hub at 0.5, bogie pivot at -0.25) turns by
    a slope of -delta / 1.5 and its pivot (x = 0) rises delta / 3. The differential pitches
    the chassis by half the left rocker's slope, -delta / 3, and the pivots' heights roll it
    by delta / 3 over the 0.8 m track."""
    delta = 0.06
    z = np.full((81, 81), 0.3)
    z[43:46, 39:42] += delta  # around (5.0, 5.5): x = 40 x 0.125, y = 44 x 0.125
    t = derive(z, 0.125, np.zeros((0, 3)), np.zeros(0), 1.0)
    qs = QuasiStatic(t, RoverStatics.from_config(rocker))
    st = qs.stance(np.array([[5.0, 5.1]]), np.array([[1.0, 0.0]]), np.zeros(1))
    assert st.hub_z[0, 2] - st.hub_z[0, 3] == pytest.approx(delta, abs=1e-12)
    assert st.pitch[0] == pytest.approx(math.atan(-delta / 3), abs=1e-9)
    assert st.roll[0] == pytest.approx(math.atan(delta / 3 / 0.8), abs=1e-9)


def test_the_uphill_side_lifts_on_a_steep_roll(rocker) -> None:
    """c2 = 1.2 (50 deg): (G_n - G_y cg / 0.4) / 6 < 0 on the uphill (left) side, so those
    wheels lift (load 0, flagged); the right ones keep theirs."""
    c2 = 1.2
    qs = QuasiStatic(_plane(0.0, c2), RoverStatics.from_config(rocker))
    st = qs.stance(np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.zeros(1))
    q = math.sqrt(1 + c2 * c2)
    assert (W / q - W * c2 / q * CG / 0.4) < 0
    assert st.lifted[0].tolist() == [True, False] * 3
    np.testing.assert_allclose(st.N[0, 0::2], 0.0)
    np.testing.assert_allclose(st.N[0, 1::2], (W / q + W * c2 / q * CG / 0.4) / 6, rtol=1e-9)


def test_exudyn_rocker_bogie_at_rest_on_a_slope_matches_the_closed_form(rocker) -> None:
    """The Exudyn tree (rockers, bogies, the differential bar) standing on a 0.15 grade with
    its wheels held: its contact loads against the closed form with its own tractions."""
    grade = 0.15
    t = _plane(grade, 0.0)
    world = RoverWorld(rocker, t, np.array([5.0, 5.0]), 0.0)
    last = {}

    def hold(s) -> bool:
        n = s.Q[world.leg_idx]
        world.set_wheels(np.zeros(6), s.v[world.wheel_idx], n)
        last.update(N=n, T=-s.Q[world.wheel_idx] / world.r, q=s.q)
        return True

    assert world.run(2.0, hold)
    # the legs lean with the chassis: their forces are the contact's normal part
    np.testing.assert_allclose(last["N"], _pitch_closed_form(grade, last["T"]), rtol=0.03)
    # the differential holds the rockers at opposite angles (the right's coordinate flipped)
    rk = last["q"][world.rocker_idx]
    assert abs(rk[0] - rk[1]) < 1e-3
