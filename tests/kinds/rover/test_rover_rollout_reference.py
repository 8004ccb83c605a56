"""The follower's kinematic rollout (`follower.rollout`, the default `rover.yaw_model`)
against closed forms: a straight path driven at the follower's speed ramp, a circle at yaw
rate v / R, the skid-steer gain of the default rover worked by hand; and symmetry: a
west-bound path on the mirrored terrain scores as the east-bound one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from sim.kinds.rover.follower import rollout, skid_turn, yaw_lag
from sim.kinds.rover.objectives import PathEvaluator
from sim.kinds.rover.terrain import derive


def test_skid_turn_of_the_default_rover_hand_worked(flat) -> None:
    """Wheel load N = 39 x 9.81 / 6 = 63.77 N: tyre k = 0.8 N / 0.1 = 510.1 N s/m, motor
    18 / 13 / 0.15^2 = 61.54 N s/m, in series c = 54.91; gain = c x SKID B sum|y| /
    (2 (c sum y^2 + k sum x^2)) = 54.91 x 4 x 0.8 x 2.4 / (2 (54.91 x 0.96 + 510.1 x 1.0))
    = 0.3746; the end wheels (|x| 0.5) leave the zone at 0.1 / 0.5 = 0.2 rad/s; beyond,
    SKID B sum|y| / (2 sum y^2) = 4 x 0.8 x 2.4 / 1.92 = 4. The yaw rate's lags follow."""
    gain, w_sat, beyond = skid_turn(flat)
    assert gain == pytest.approx(0.3746, abs=2e-4)
    assert w_sat == pytest.approx(0.2) and beyond == pytest.approx(4.0)
    # yaw inertia 30 (1.2^2 + 0.6^2) / 12 + 1.5 x (1.0 + 0.96) = 7.44 kg m^2 over the yaw
    # moment's slope 54.91 x 0.96 + 510.1 = 562.8 N m s (saturated: 52.71)
    fast, slow = yaw_lag(flat)
    assert fast == pytest.approx(7.44 / 562.8, rel=1e-3)
    assert slow == pytest.approx(7.44 / 52.71, rel=1e-3)


def test_a_straight_path_is_driven_at_the_speed_ramp(flat) -> None:
    """East along y = 4 from x = 2 to 10 on the path's line: heading 0 throughout, speed
    rising by ACCEL dt = 0.1 m/s per 0.2 s step to cruise (so x = 2 + 0.02 j (j + 1) / 2 m
    over the first ten steps), then 0.2 m a step; stopping within goal_tol (0.5 m) of the
    end, slowed to 0.8 x the distance left."""
    path = np.column_stack([np.linspace(2.0, 10.0, 33), np.full(33, 4.0)])
    ro = rollout(path[None], np.array([33]), flat)
    j = np.arange(11)
    assert ro.xy[0, :11, 0] == pytest.approx(2.0 + 0.02 * j * (j + 1) / 2)
    assert np.abs(ro.xy[0, :, 1] - 4.0).max() < 1e-12 and np.abs(ro.yaw[0]).max() < 1e-12
    n = int(ro.moving[0].sum())
    x = ro.xy[0, : n + 1, 0]
    assert np.diff(x)[10:20] == pytest.approx(np.full(10, 0.2))
    assert 9.5 <= x[-1] < 9.5 + 0.2 and np.all(np.diff(x) > 0)
    assert np.diff(x)[-1] == pytest.approx(min(0.2, 0.8 * (10.0 - x[-2]) * 0.2))


def test_a_circle_is_driven_at_yaw_rate_v_over_r(flat) -> None:
    """Seven eighths of a 120-gon of radius 5 m, anticlockwise: in its middle half the rover
    runs inside the path on the circle whose tangent meets the path one lookahead ahead,
    r = sqrt(5^2 - 1.2^2) = 4.854 m (pure pursuit cuts a circle so; the yaw integral, held at
    its limit, leaves 0.02 rad of heading error), turning at cruise / r = 0.206 rad/s."""
    R, c = 5.0, np.array([6.0, 6.0])
    a = np.linspace(-math.pi / 2, 1.25 * math.pi, 106)
    path = c + R * np.column_stack([np.cos(a), np.sin(a)])
    ro = rollout(path[None], np.array([106]), flat)
    n = int(ro.moving[0].sum())
    rate = np.diff(ro.yaw[0, : n + 1]) / ro.dt
    steady = slice(n // 4, 3 * n // 4)
    r_ss = math.sqrt(R**2 - 1.2**2)
    # (the rate swings about the ends' saturation at 0.2 rad/s, slowing the rover a little)
    speed = np.linalg.norm(np.diff(ro.xy[0, : n + 1], axis=0), axis=1)[steady].mean() / ro.dt
    assert 0.95 < speed <= 1.0
    assert float(np.mean(rate[steady])) == pytest.approx(speed / r_ss, rel=0.02)
    r = np.linalg.norm(ro.xy[0, : n + 1] - c, axis=1)
    assert np.abs(r[n // 2 : n - 5] - r_ss).max() < 0.02  # the chord to the target taken as L


def _rough(seed: int, n: int = 81) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return ndimage.gaussian_filter(rng.standard_normal((n, n)), 4.0) * 3.0


def _evaluator(cfg, z: np.ndarray, res: float) -> PathEvaluator:
    return PathEvaluator(derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0), cfg)


def test_west_bound_on_the_mirrored_terrain_scores_as_east_bound(flat) -> None:
    """The east-bound wiggle on T and its mirror image (x -> size - x: heading west, across
    +-pi) on T mirrored in x: the rollouts mirror each other, f1..f4 and the tilt agree; and
    on T turned half round with the path (a rotation) too."""
    n, res = 81, 0.2
    size = (n - 1) * res
    z = _rough(21)
    x = np.linspace(2.0, 13.0, 45)
    east = np.column_stack([x, 8.0 + 0.8 * np.sin(1.3 * x)])
    west = np.column_stack([size - east[:, 0], east[:, 1]])
    a, b = _evaluator(flat, z, res), _evaluator(flat, z[:, ::-1], res)
    ra, rb = (rollout(p[None], np.array([45]), flat) for p in (east, west))
    assert rb.xy[..., 0] == pytest.approx(size - ra.xy[..., 0], abs=1e-9)
    assert rb.xy[..., 1] == pytest.approx(ra.xy[..., 1], abs=1e-9)
    ma = a.evaluate(east[None], np.array([45]))
    mb = b.evaluate(west[None], np.array([45]))
    assert ma.F[0, 1] > 0.3 * ma.F[0, 3] and ma.F[0, 2] > 0  # it climbs and turns
    got, want = mb.F, ma.F
    assert got == pytest.approx(want, rel=1e-6)
    assert mb.max_tilt == pytest.approx(ma.max_tilt, rel=1e-6)
    turned = _evaluator(flat, z[::-1, ::-1], res)
    half = turned.evaluate((size - east)[None], np.array([45])).F
    assert half == pytest.approx(want, rel=1e-6)
