"""The built-in path follower on hand-worked poses: which way it turns, a target behind, a
heading error of exactly +-pi, an unwrapped yaw, speed limits, the target's choice, and a
west-bound drive that commands the east-bound one mirrored.

Formulas assumed (the follower as it stands, see `follower.PathFollower`), default rover and
sim: cruise v0 = 1 m/s, lookahead 1.2 m, track 0.8 m, wheel radius 0.15 m, dt = 1 / 20 s;
alpha = wrap(atan2(target - p) - yaw); v = min(v0 max(0, cos alpha), 0.8 d_goal,
v_prev + 0.5 dt); I = clip(I + (v - v_meas) dt, +-0.5); v_cmd = v + 1.5 I;
J = clip(J + alpha dt, +-1); yaw rate = 2 v0 / 1.2 alpha + 0.5 J; half = 0.5 0.8 4 yaw rate;
wheels [left, right] x 3 = (v_cmd -+ half) / 0.15.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kinds.rover.follower import PathFollower
from tests.kinds.rover.rover_cases import FLAT, rover

DT = 0.05
LINE = np.column_stack([np.linspace(0.0, 10.0, 101), np.zeros(101)])


def _obs(x: float, y: float, yaw: float, speed: float = 0.0) -> dict:
    return {"pose": {"position": [x, y, 0.3], "yaw": yaw}, "speed": speed}


def _wheels(v_cmd: float, yaw_rate: float) -> list[float]:
    half = 0.5 * 0.8 * 4.0 * yaw_rate
    return [(v_cmd - half) / 0.15, (v_cmd + half) / 0.15] * 3


def _first_step(alpha: float, v: float, v_meas: float = 0.0) -> list[float]:
    """The command of a fresh follower: I = (v - v_meas) dt, J = alpha dt (unclipped)."""
    i = (v - v_meas) * DT
    return _wheels(v + 1.5 * i, 2.0 / 1.2 * alpha + 0.5 * alpha * DT)


def test_straight_ahead_first_step_hand_worked(flat) -> None:
    """On the path facing along it: no turn, the speed ramps to 0.5 dt = 0.025 m/s, plus the
    speed integral 1.5 x 0.025 dt: every wheel (0.025 + 0.001875) / 0.15 rad/s."""
    f = PathFollower(LINE, flat)
    out = f(0, 0.0, _obs(0.0, 0.0, 0.0))["wheels"]
    assert out == pytest.approx([0.026875 / 0.15] * 6)
    assert f.s == pytest.approx(np.linspace(0.0, 10.0, 101))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_target_to_the_left_turns_left(flat, side: float) -> None:
    """Half a metre right of the path (target to the left, alpha = atan2(0.5, 1.2)): the right
    wheels run faster; mirrored, the left ones, by the same amounts."""
    f = PathFollower(LINE, flat)
    out = f(0, 0.0, _obs(0.0, -0.5 * side, 0.0))["wheels"]
    alpha = side * math.atan2(0.5, 1.2)
    assert out == pytest.approx(_first_step(alpha, 0.025))
    left, right = out[0::2], out[1::2]
    assert all((r - lft) * side > 1.0 for lft, r in zip(left, right, strict=True))


@pytest.mark.parametrize(("yaw", "sign"), [(math.pi, -1.0), (-math.pi, 1.0)])
def test_a_target_straight_behind_turns_on_the_spot(flat, yaw: float, sign: float) -> None:
    """Facing exactly away (heading error +-pi): no forward speed, the sides opposite at the
    yaw rate of |alpha| = pi (not 2 pi)."""
    f = PathFollower(LINE, flat)
    out = f(0, 0.0, _obs(2.0, 0.0, yaw))["wheels"]
    assert out == pytest.approx(_wheels(0.0, sign * (2.0 / 1.2 * math.pi + 0.5 * math.pi * DT)))
    assert out[0] == pytest.approx(-out[1]) and f.v_ref == 0.0


@pytest.mark.parametrize("turns", [1, -1, 2, -3])
def test_the_yaw_is_taken_modulo_a_full_turn(flat, turns: int) -> None:
    """Exudyn's yaw is a joint angle that keeps counting: yaw + 2 pi k commands as yaw."""
    for yaw in (0.3, -2.9, 3.1):
        a, b = PathFollower(LINE, flat), PathFollower(LINE, flat)
        obs = _obs(1.0, 0.4, yaw)
        turned = _obs(1.0, 0.4, yaw + 2 * math.pi * turns)
        assert b(0, 0.0, turned)["wheels"] == pytest.approx(a(0, 0.0, obs)["wheels"], abs=1e-9)


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def _east_drive(flat, steps: int = 160):
    """A kinematic skid-steer drive of the east-bound wiggly path: poses and commands."""
    x = np.linspace(1.0, 11.0, 81)
    path = np.column_stack([x, 5.0 + 0.7 * np.sin(1.1 * x)])
    f = PathFollower(path, flat)
    pose = np.array([1.0, 5.0, 0.6])
    poses, cmds = [], []
    v = 0.0
    for k in range(steps):
        poses.append((pose.copy(), v))
        w = np.asarray(f(k, k * DT, _obs(pose[0], pose[1], pose[2], v))["wheels"])
        cmds.append(w)
        left, right = 0.15 * w[0], 0.15 * w[1]
        v, rate = 0.5 * (left + right), (right - left) / (0.8 * 4.0)
        pose = pose + DT * np.array([v * math.cos(pose[2]), v * math.sin(pose[2]), rate])
        pose[2] = _wrap(pose[2])
    return path, poses, np.array(cmds)


def test_west_bound_commands_the_east_bound_drive_mirrored(flat) -> None:
    """The path and every pose mirrored in x (x -> 12 - x, yaw -> pi - yaw, headings crossing
    +-pi): the follower commands the east-bound speeds with left and right swapped."""
    path, poses, cmds = _east_drive(flat)
    yaws = np.array([p[2] for p, _ in poses])
    assert yaws.min() < -0.2 and yaws.max() > 0.2  # the heading crosses 0 both ways
    assert np.ptp(cmds[:, 0] - cmds[:, 1]) > 2.0  # and the rover turns both ways
    west = PathFollower(np.column_stack([12.0 - path[:, 0], path[:, 1]]), flat)
    for k, ((p, v), w) in enumerate(zip(poses, cmds, strict=True)):
        out = west(k, k * DT, _obs(12.0 - p[0], p[1], _wrap(math.pi - p[2]), v))["wheels"]
        assert out == pytest.approx(w[[1, 0, 3, 2, 5, 4]], rel=1e-9, abs=1e-9)


def test_a_half_turned_drive_commands_the_same(flat) -> None:
    """The path and poses turned by 180 degrees about (6, 5) (a rotation: no side swap): the
    same wheel speeds at every step."""
    path, poses, cmds = _east_drive(flat, 120)
    turned = PathFollower(np.column_stack([12.0 - path[:, 0], 10.0 - path[:, 1]]), flat)
    for k, ((p, v), w) in enumerate(zip(poses, cmds, strict=True)):
        out = turned(k, k * DT, _obs(12.0 - p[0], 10.0 - p[1], _wrap(p[2] + math.pi), v))
        assert out["wheels"] == pytest.approx(w, rel=1e-9, abs=1e-9)


def test_north_and_south_bound_turn_the_same_way(flat) -> None:
    """North along x = 5 with the target half a metre to the west is a left turn, as is
    south with it to the east."""
    north = np.column_stack([np.full(101, 5.0), np.linspace(0.0, 10.0, 101)])
    for path, pose in ((north, (5.5, 0.0, math.pi / 2)), (north[::-1], (4.5, 10.0, -math.pi / 2))):
        out = PathFollower(path, flat)(0, 0.0, _obs(*pose))["wheels"]
        assert out == pytest.approx(_first_step(math.atan2(0.5, 1.2), 0.025))


# -- speed limits ---------------------------------------------------------------------------
def test_speed_ramps_at_the_acceleration_limit_up_to_cruise(flat) -> None:
    """Tracking perfectly on a straight: v rises by 0.5 dt per step to the 1 m/s cruise and no
    further; the wheels carry v (the speed integral stays 0)."""
    f = PathFollower(LINE, flat)
    v_meas = 0.0
    for k in range(60):
        x = 0.0
        out = f(k, k * DT, _obs(x, 0.0, 0.0, v_meas))["wheels"]
        want = min(1.0, 0.025 * (k + 1))
        assert f.v_ref == pytest.approx(want)
        assert 0.15 * np.mean(out) == pytest.approx(want + 1.5 * f.integral)
        f.integral = 0.0
        v_meas = want


def test_slowing_for_the_goal_and_for_a_large_heading_error(flat) -> None:
    """At cruise already: 0.5 m from the goal v = 0.8 x 0.5; with the target 1 rad off to the
    side v = cos(1) (the speed measured, so no integral)."""
    f = PathFollower(LINE, flat)
    f.idx, f.v_ref = 90, 1.0
    out = f(0, 0.0, _obs(9.5, 0.0, 0.0, 0.4))["wheels"]
    assert f.v_ref == pytest.approx(0.4) and out == pytest.approx([0.4 / 0.15] * 6)
    g = PathFollower(LINE, flat)
    g.v_ref = 1.0
    yaw = -1.0  # target 1.2 m ahead on the path, the rover facing 1 rad right of it
    out = g(0, 0.0, _obs(0.0, 0.0, yaw, math.cos(1.0)))["wheels"]
    assert g.v_ref == pytest.approx(math.cos(1.0))
    assert out == pytest.approx(_wheels(math.cos(1.0), 2.0 / 1.2 + 0.5 * DT))


@pytest.mark.parametrize(("v_meas", "held"), [(100.0, -0.5), (-100.0, 0.5)])
def test_the_speed_integral_is_held_within_half_a_metre(flat, v_meas: float, held: float):
    """A wild speed measurement moves the integral at most to +-0.5: v_cmd = v +- 0.75."""
    f = PathFollower(LINE, flat)
    out = f(0, 0.0, _obs(0.0, 0.0, 0.0, v_meas))["wheels"]
    assert f.integral == held and out == pytest.approx([(0.025 + 1.5 * held) / 0.15] * 6)


def test_the_yaw_integral_is_held_within_one_radian_second(flat) -> None:
    """A heading error held at 1 rad for 30 steps: J = min(1, 30 x 0.05) = 1."""
    f = PathFollower(LINE, flat)
    f.v_ref = 1.0
    for k in range(30):
        out = f(k, k * DT, _obs(0.0, 0.0, -1.0, math.cos(1.0)))["wheels"]
        assert f.yaw_integral == pytest.approx(min(1.0, (k + 1) * DT))
    assert out == pytest.approx(_wheels(math.cos(1.0), 2.0 / 1.2 + 0.5), abs=1e-9)
    for k in range(60):
        f(k, k * DT, _obs(0.0, 0.0, 1.0, math.cos(1.0)))
    assert f.yaw_integral == pytest.approx(-1.0)


def test_a_slower_control_rate_ramps_faster_per_step(flat) -> None:
    """At 10 Hz the first step allows 0.5 x 0.1 m/s."""
    cfg = rover(FLAT, **{"sim.control_hz": "10"})
    f = PathFollower(LINE, cfg)
    out = f(0, 0.0, _obs(0.0, 0.0, 0.0, 0.05))["wheels"]
    assert f.v_ref == pytest.approx(0.05) and out == pytest.approx([0.05 / 0.15] * 6)


# -- the target ------------------------------------------------------------------------------
def test_the_closest_point_is_searched_forwards_in_a_window(flat) -> None:
    """The first search covers the path's first 40 points only; later ones never go back."""
    f = PathFollower(LINE, flat)
    f(0, 0.0, _obs(8.0, 0.0, 0.0))
    assert f.idx == 39  # x = 3.9, the window's last point
    f(1, DT, _obs(3.0, 0.5, 0.0))
    assert f.idx == 39
    f(2, 2 * DT, _obs(5.0, 0.0, 0.0))
    assert f.idx == 50


def test_the_target_is_interpolated_along_a_bent_path(flat) -> None:
    """Points 1 m apart turning north at (1, 0): 1.2 m along is (1, 0.2); from (0, 0.3) facing
    east alpha = atan2(-0.1, 1)."""
    path = np.array([[0.0, 0.0, 0.1], [1.0, 0.0, 0.2], [1.0, 1.0, 0.3], [1.0, 2.0, 0.1]])
    f = PathFollower(path, flat)
    out = f(0, 0.0, _obs(0.0, 0.3, 0.0))["wheels"]
    assert out == pytest.approx(_first_step(math.atan2(-0.1, 1.0), 0.025))
    assert f.s == pytest.approx([0.0, 1.0, 2.0, 3.0])


def test_the_last_segment_is_interpolated_too(flat) -> None:
    """1.2 m on from (1, 0) is (1, 1.2), short of the end (1, 2): from (1.2, 0) facing north
    alpha = atan2(1.2, -0.2) - pi / 2."""
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [1.0, 2.0]])
    f = PathFollower(path, flat)
    out = f(0, 0.0, _obs(1.2, 0.0, math.pi / 2))["wheels"]
    alpha = math.atan2(1.2, -0.2) - math.pi / 2
    assert f.idx == 1 and out == pytest.approx(_first_step(alpha, 0.025))


def test_the_turn_gain_scales_with_the_cruise_speed(flat) -> None:
    """At 2 m/s cruise the proportional yaw gain is 2 x 2 / 1.2."""
    cfg = rover(FLAT, **{"rover.speed": "2", "rover.max_wheel_speed": "20"})
    f = PathFollower(LINE, cfg)
    out = f(0, 0.0, _obs(0.0, -0.5, 0.0))["wheels"]
    alpha = math.atan2(0.5, 1.2)
    assert out == pytest.approx(
        _wheels(0.025 + 1.5 * 0.025 * DT, 4.0 / 1.2 * alpha + 0.5 * alpha * DT)
    )


def test_the_goal_is_the_target_over_the_last_stretch(flat) -> None:
    """Less than a lookahead from the end: the target is the end point itself."""
    f = PathFollower(LINE, flat)
    f.idx = 90
    f.v_ref = 1.0
    out = f(0, 0.0, _obs(9.5, 0.3, 0.0))["wheels"]
    alpha = math.atan2(-0.3, 0.5)
    v = min(math.cos(alpha), 0.8 * math.hypot(0.5, 0.3))
    assert out == pytest.approx(_first_step(alpha, v))
