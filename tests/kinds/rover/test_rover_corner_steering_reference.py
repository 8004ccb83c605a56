"""Corner steering (`rover.steering: corner`) against geometry worked by hand: the follower's
Ackermann-like commands (every wheel rolling perpendicular to its ray from the turn's centre
on the middle axle's line), the model's stance in a level turn (no scrub, no opposite
drives, wheel speeds as each wheel's distance from the centre), the rollout turning at the
rate asked, and the Exudyn tree steering its corner wheels (a turn without the sides'
opposite drives: turning under 10 % of f3).

Default rover: wheels at x = 0.5, 0, -0.5 m, y = +-0.4 m, radius 0.15 m."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.core.scenario import ScenarioError, parse_scenario
from sim.kinds.rover.drive import simulate
from sim.kinds.rover.follower import PathFollower, corner_commands, rollout
from sim.kinds.rover.quasistatic import QuasiStatic, RoverStatics
from sim.kinds.rover.terrain import build_terrain, derive
from tests.kinds.rover.rover_cases import FLAT, rover

X = np.array([0.5, 0.5, 0.0, 0.0, -0.5, -0.5])
Y = np.array([0.4, -0.4, 0.4, -0.4, 0.4, -0.4])


@pytest.fixture
def corner():
    return rover(FLAT, **{"rover.steering": "corner"})


@pytest.mark.parametrize(("v", "w"), [(1.0, 0.25), (0.6, -0.4), (1.0, 0.0)])
def test_commands_roll_each_wheel_about_the_turns_centre(corner, v: float, w: float) -> None:
    """Centre (0, v / w): wheel i's heading is perpendicular to (x_i, y_i - v / w) and its
    rim speed is |w| times its distance from the centre (v straight ahead)."""
    wheels, steer = corner_commands(v, w, corner)
    delta = np.zeros(6)
    delta[[0, 1, 4, 5]] = steer
    heading = np.column_stack([np.cos(delta), np.sin(delta)])
    if w == 0.0:
        assert np.allclose(delta, 0.0) and np.allclose(wheels, v / 0.15)
        return
    ray = np.column_stack([X, Y - v / w])
    assert np.abs(np.sum(heading * ray, axis=1)).max() < 1e-12
    assert np.allclose(np.abs(wheels) * 0.15, abs(w) * np.linalg.norm(ray, axis=1))
    # front wheels steer into the turn, rear ones out of it
    assert np.sign(steer[0]) == np.sign(w) and np.sign(steer[2]) == -np.sign(w)


def test_steering_is_held_within_max_steer() -> None:
    """On the spot (v = 0) the corner wheels stand at -atan(x / y) = -+0.896 rad (centre at the
    middle of the rover): held at max_steer 0.5 rad, each rolls at the velocity's part along
    its heading, w (x sin d - y cos d)."""
    cfg = rover(FLAT, **{"rover.steering": "corner", "rover.max_steer": "0.5"})
    wheels, steer = corner_commands(0.0, 0.5, cfg)
    assert np.allclose(steer, [-0.5, 0.5, 0.5, -0.5])
    d = np.zeros(6)
    d[[0, 1, 4, 5]] = steer
    assert np.allclose(wheels * 0.15, 0.5 * (X * np.sin(d) - Y * np.cos(d)))
    free, _ = corner_commands(0.0, 0.5, rover(FLAT, **{"rover.steering": "corner"}))
    assert np.allclose(np.abs(free[[0, 1, 4, 5]]) * 0.15, 0.5 * math.hypot(0.5, 0.4))


def test_the_follower_steers_with_corner_steering(corner) -> None:
    """A target to the left: the follower asks the yaw rate of its law (no SKID factor) and
    commands the corner geometry for it."""
    path = np.column_stack([np.linspace(0.0, 10.0, 101), np.full(101, 0.5)])
    out = PathFollower(path, corner)(
        0, 0.0, {"pose": {"position": [0, 0, 0.3], "yaw": 0.0}, "speed": 0.0}
    )
    alpha = math.atan2(0.5, 1.2)  # the target 1.2 m along the path, 0.5 m to the left
    rate = 2.0 / 1.2 * alpha + 0.5 * alpha * 0.05
    v_cmd = 0.025 * (1 + 1.5 * 0.05)
    wheels, steer = corner_commands(v_cmd, rate, corner)
    assert out["wheels"] == pytest.approx(wheels.tolist(), rel=1e-6)
    assert out["steer"] == pytest.approx(steer.tolist(), rel=1e-6)


def test_a_level_turn_steered_neither_scrubs_nor_drives_the_sides_apart(corner, flat) -> None:
    """Level ground, kappa = 0.3 1/m at 1 m/s: equal loads W / 6, no lateral force, each drive
    C_rr W / 6 (no climb), so no turning power; the skid-steered rover's turning power is
    most of its power. Wheel speeds (units v / r): each wheel's distance from the centre
    times kappa, (c d_i - D / motor) with c the grip-weighted fit of the needs."""
    t = derive(np.full((41, 41), 0.3), 0.25, np.zeros((0, 3)), np.zeros(0), 1.0)
    pose = (np.array([[5.0, 5.0]]), np.array([[1.0, 0.0]]), np.array([0.3]))
    st = QuasiStatic(t, RoverStatics.from_config(corner)).stance(*pose)
    W = 39.0 * 9.81
    assert np.allclose(st.N, W / 6) and np.allclose(st.S, 0.0)
    assert np.allclose(st.drive, 0.01 * W / 6)
    assert st.power_turning[0] == pytest.approx(0.0, abs=1e-12)
    d = np.hypot(1.0 - 0.3 * Y, 0.3 * X)  # distance from the centre, times kappa
    motor = 18.0 / 13.0 / 0.15**2
    droop = 0.01 * W / 6 / motor
    c = np.sum(d * (d + droop)) / np.sum(d * d)  # equal grips
    assert np.allclose(st.omega[0], c * d - droop)
    skid = QuasiStatic(t, RoverStatics.from_config(flat)).stance(*pose)
    assert skid.power_turning[0] > 0.5 * skid.power[0]


def test_the_rollout_turns_at_the_rate_asked(corner) -> None:
    """A circle of radius 5 m: steered, the yaw rate follows the command within a control
    step, so the rollout's steady rate is v / r on pure pursuit's circle r = sqrt(5^2 - 1.2^2)
    (the yaw integral then stays small)."""
    R, c = 5.0, np.array([6.0, 6.0])
    a = np.linspace(-math.pi / 2, 1.25 * math.pi, 106)
    path = c + R * np.column_stack([np.cos(a), np.sin(a)])
    ro = rollout(path[None], np.array([106]), corner)
    n = int(ro.moving[0].sum())
    rate = np.diff(ro.yaw[0, : n + 1]) / ro.dt
    steady = slice(n // 4, 3 * n // 4)
    speed = np.linalg.norm(np.diff(ro.xy[0, : n + 1], axis=0), axis=1)[steady].mean() / ro.dt
    assert speed == pytest.approx(1.0, abs=1e-3)
    assert float(np.mean(rate[steady])) == pytest.approx(1.0 / math.sqrt(R**2 - 1.2**2), rel=0.02)


def test_the_rollouts_first_step_turns_as_commanded(corner) -> None:
    """A corner 1.1 m ahead (east from (0, 0) in 0.275 m steps, then north to (1.1, 5)),
    starting east: the target 1.2 m along is (1.1, 0.1), alpha = atan(0.1 / 1.1); the
    command 2 / 1.2 alpha + 0.5 alpha 0.2 (yaw PI, dt = 0.2 s) is reached but for the lag
    of one control step, 1 - exp(-0.2 / 0.05); the speed ramps to 0.1 m/s, along the mean
    heading of the step."""
    path = np.array([[0.275 * i, 0.0] for i in range(5)] + [[1.1, 5.0]])
    ro = rollout(path[None], np.array([6]), corner)
    assert ro.yaw[0, 0] == 0.0
    alpha = math.atan(0.1 / 1.1)
    rate = (2.0 / 1.2 * alpha + 0.5 * alpha * 0.2) * (1.0 - math.exp(-4.0))
    assert ro.yaw[0, 1] == pytest.approx(rate * 0.2, rel=1e-9)
    mid = 0.5 * rate * 0.2
    assert ro.xy[0, 1] == pytest.approx([0.02 * math.cos(mid), 0.02 * math.sin(mid)], rel=1e-9)


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [("steering", "tank", "skid"), ("suspension", "springy", "rocker_bogie")],
)
def test_bad_modes_are_located(key: str, value: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(FLAT + f"rover: {{{key}: {value}}}\n", "s.yaml")
    lines = [str(i) for i in info.value.issues]
    assert any(line.startswith("s.yaml:8:") and f"rover.{key}" in line for line in lines), lines
    assert any(fragment in line for line in lines), lines


def test_suspension_shorthand_and_full_form(corner) -> None:
    a = rover(FLAT, **{"rover.suspension": "rocker_bogie"}).rover.suspension
    b = rover(
        FLAT + "rover: {suspension: {kind: rocker_bogie, stiffness: 1500}}\n"
    ).rover.suspension
    assert a == b and a.kind == "rocker_bogie"
    assert corner.rover.suspension.kind == "rigid"  # the defaults


@pytest.mark.slow
def test_exudyn_corner_steering_turns_without_opposite_drives(corner) -> None:
    """An S-bend driven in Exudyn with the corner wheels steered: the turning part of f3 (the
    sides' opposite drives) stays under 10 % of f3, the rover reaching the goal."""
    x = np.linspace(2.0, 10.0, 41)
    path = np.column_stack([x, 4.0 + 1.2 * np.sin(2 * math.pi * (x - 2.0) / 8.0)])
    res = simulate(corner, build_terrain(corner), path)
    s = res.summary
    assert s["reached"], s["ended"]
    parts = s["f3_parts"]
    assert parts["turning"] <= 0.1 * (parts["turning"] + parts["terrain"]), parts
    assert s["physics"]["wheel_off_ground_share"] < 0.05


def test_the_casadi_twin_takes_the_rocker_bogies_loads() -> None:
    """One segment of IPOPT's twin on a 0.25 grade, heading uphill, not turning: its f2 per
    metre is the smoothed max over the wheels of sqrt(T^2 + 0.5^2) / N (log-sum-exp, beta 20)
    with the rocker-bogie's loads N in closed form for equal tractions G_x / 6 (see
    test_rover_rocker_bogie_reference), each side's G_x / 2 then shared by grip: tyre
    0.8 N / 0.1 in series with the motor 18 / 13 / 0.15^2; the loads kept off zero as
    (N + sqrt(N^2 + (1e-3 m g)^2)) / 2."""
    from sim.kinds.rover.refine import _segment_function
    from tests.kinds.rover.test_rover_rocker_bogie_reference import W, _pitch_closed_form

    cfg = rover(FLAT, **{"rover.suspension": "rocker_bogie"})
    grade = 0.25
    surf = np.array([[0.3 + grade * x, grade, 0.0] for x in X]).reshape(-1)
    out = _segment_function(RoverStatics.from_config(cfg))(surf, 0.0, [1.0, 0.0], 0.0, 1.0)
    f = np.asarray(out[0]).reshape(-1)
    T = W * grade / math.sqrt(1 + grade**2) / 6
    N = _pitch_closed_form(grade, np.full(6, T))
    k = 0.8 * N / 0.1
    motor = 18.0 / 13.0 / 0.15**2
    g = k * motor / (k + motor)
    side = np.where(np.arange(6) % 2 == 0, g[0::2].sum(), g[1::2].sum())
    n_pos = 0.5 * (N + np.sqrt(N**2 + (1e-3 * W) ** 2))  # kept off zero, smoothly
    r = np.sqrt((3 * T * g / side) ** 2 + 0.25) / n_pos
    top = r.max()
    assert f[1] == pytest.approx(top + math.log(np.exp(20 * (r - top)).sum()) / 20, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("over", "rel_f3"),
    [({"rover.suspension": "rocker_bogie"}, 0.1), ({"rover.steering": "corner"}, 0.45)],
    ids=["rocker_bogie", "corner"],
)
def test_the_casadi_twin_follows_the_mode(over: dict, rel_f3: float) -> None:
    """IPOPT's smooth twin of the model takes the rocker-bogie's statics and corner steering
    too: its f3 at the GA's path near the model's (rocker-bogie within 10 %; corner, where
    f3 is small and the twin drives at cruise speed without the rollout's speed ramp, within
    45 %), far from what scrub would add."""
    from sim.kinds.rover.problem import RoverProblem
    from tests.kinds.rover.rover_cases import HILLY

    p = RoverProblem(rover(HILLY, **over))
    x = np.array([6.0, 2.0, 3.0, 6.0])
    smooth = p.single("f3").refinement(x).info["smooth_seed"]["f3"]
    assert smooth == pytest.approx(p.evaluate(x[None]).F[0, 2], rel=rel_f3)
