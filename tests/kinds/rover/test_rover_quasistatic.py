"""The quasi-static 6-wheel model: loads and tractions on level, sloped and turning ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kinds.rover.quasistatic import G, QuasiStatic, RoverStatics, wheel_ratio
from sim.kinds.rover.terrain import derive


def _model(cfg, slope_x: float = 0.0, slope_y: float = 0.0):
    n, res = 41, 0.25
    X, Y = np.meshgrid(np.arange(n) * res, np.arange(n) * res)
    z = slope_x * X + slope_y * Y
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    return QuasiStatic(t, RoverStatics.from_config(cfg))


POSE = (np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]))


def test_level_ground_shares_the_weight(flat) -> None:
    m = _model(flat)
    st = m.stance(*POSE, np.zeros(1))
    W = m.s.mass * G
    assert st.N[0] == pytest.approx(np.full(6, W / 6))
    assert st.T[0] == pytest.approx(np.zeros(6), abs=1e-9)
    assert st.drive[0] == pytest.approx(np.full(6, flat.rover.rolling_resistance * W / 6))
    assert st.tilt[0] == pytest.approx(0.0) and wheel_ratio(st.omega)[0] == pytest.approx(1.0)


def test_climbing_loads_the_rear_and_needs_traction(flat) -> None:
    a = math.tan(0.2)
    st = _model(flat, slope_x=a).stance(*POSE, np.zeros(1))
    W = _model(flat).s.mass * G
    assert st.N[0].sum() == pytest.approx(W * math.cos(0.2), rel=1e-9)
    assert st.T[0].sum() == pytest.approx(W * math.sin(0.2), rel=1e-9)
    assert st.pitch[0] == pytest.approx(0.2)
    front, rear = st.N[0][:2].sum(), st.N[0][4:].sum()
    assert rear > front
    # the load moves to the rear by the pull times the height of the centre of mass
    x = _model(flat).s.wheel_xy[:, 0]
    assert float(st.N[0] @ x) == pytest.approx(-W * math.sin(0.2) * _model(flat).s.cg)


def test_side_slope_loads_the_downhill_side(flat) -> None:
    st = _model(flat, slope_y=math.tan(0.15)).stance(*POSE, np.zeros(1))
    left, right = st.N[0][0::2].sum(), st.N[0][1::2].sum()
    assert right > left  # the terrain rises to the left (+y)
    assert st.roll[0] == pytest.approx(0.15)


def test_turning_needs_opposite_tractions_that_cancel(flat) -> None:
    st = _model(flat).stance(*POSE, np.array([0.1]))  # turning left
    T = st.T[0]
    assert T.sum() == pytest.approx(0.0, abs=1e-9)
    assert np.all(T[1::2] > 0) and np.all(T[0::2] < 0)  # right side drives, left brakes
    s = RoverStatics.from_config(flat)
    x, y = s.wheel_xy[:, 0], s.wheel_xy[:, 1]
    slip = np.clip(0.1 * s.speed * x / s.zone, -1, 1)
    assert float(-y @ T) == pytest.approx(s.mu * float(np.sum(st.N[0] * x * slip)))


@pytest.mark.parametrize(("bump", "lifts"), [(0.05, False), (0.4, True)])
def test_a_bump_under_one_wheel_loads_it(flat, bump: float, lifts: bool) -> None:
    m = _model(flat)
    h = m.terrain.heights.copy()
    wp = m.wheels(*POSE)[0]
    i, j = (np.round(wp[0] / 0.25)).astype(int)
    h[j - 1 : j + 2, i - 1 : i + 2] += bump
    t = derive(h, 0.25, np.zeros((0, 3)), np.zeros(0), 1.0)
    st = QuasiStatic(t, m.s).stance(*POSE, np.zeros(1))
    assert st.N[0, 0] > m.s.mass * G / 6  # the bumped wheel carries more than its share
    if not lifts:
        assert st.N[0, 0] == st.N[0].max()
    assert st.N[0].sum() == pytest.approx(m.s.mass * G * math.cos(st.tilt[0]), rel=1e-6)
    assert np.all(st.N[0] >= 0) and bool(st.lifted[0].any()) == lifts


def test_no_wheel_pulls_more_than_its_friction(flat) -> None:
    """Climbing steeply over a bump: a nearly unloaded wheel cannot hold its equal share, the
    others take it over; the total pull is still the weight's share along the slope."""
    m = _model(flat, slope_x=math.tan(0.45))
    h = m.terrain.heights.copy()
    wp = m.wheels(*POSE)[0]
    i, j = (np.round(wp[2] / 0.25)).astype(int)  # under the middle-left wheel
    h[j - 1 : j + 2, i - 1 : i + 2] -= 0.06
    t = derive(h, 0.25, np.zeros((0, 3)), np.zeros(0), 1.0)
    st = QuasiStatic(t, m.s).stance(*POSE, np.zeros(1))
    cap = m.s.mu * st.N[0]
    assert np.all(np.abs(st.T[0]) <= cap + 1e-9)
    assert np.isclose(np.abs(st.T[0]), cap).any()  # the limit was reached somewhere
    assert st.T[0].sum() == pytest.approx(m.s.mass * G * math.sin(st.pitch[0]), rel=1e-6)
