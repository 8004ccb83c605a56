"""The Exudyn rover: it stands, drives, climbs, turns like the quasi-static model says, keeps
its wheels on the ground and its energy balance, and takes any controller in lock step."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim.kinds.rover.drive import ActionError, simulate
from sim.kinds.rover.objectives import PathEvaluator
from sim.kinds.rover.quasistatic import G
from sim.kinds.rover.terrain import build_terrain
from tests.kinds.rover.rover_cases import FLAT, rover

pytestmark = pytest.mark.slow

LINE = np.column_stack([np.linspace(2.0, 10.0, 33), np.full(33, 4.0)])
RAMP = FLAT.replace(
    "resolution: 0.25}",
    "resolution: 0.25, ramps: [{start: [4, 4], end: [8, 4], width: 6, height: 0.6}]}",
)


def _hold(wheels: list[float]):
    def controller(step: int, t: float, obs: dict) -> dict:
        return {"wheels": [min(1.0, t / 1.5) * w for w in wheels]}

    return controller


def test_rover_stands_on_its_wheels(flat) -> None:
    res = simulate(flat, build_terrain(flat), LINE, controller=_hold([0.0] * 6), duration=1.5)
    last = res.records[-1]["wheels"]
    mass = PathEvaluator(build_terrain(flat), flat).statics.mass
    assert sum(last["normal"]) == pytest.approx(mass * G, rel=0.01)
    assert np.ptp(last["normal"]) < 0.02 * mass * G / 6
    phys = res.summary["physics"]
    assert phys["max_penetration"] < 2e-3 and phys["max_vertical_speed"] < 0.05
    assert abs(res.records[-1]["position"][0] - 2.0) < 1e-3  # it does not creep


def test_rover_drives_the_path_and_the_controller_sees_json(flat) -> None:
    seen: list[tuple[int, float]] = []

    def spy(step: int, t: float, obs: dict) -> dict:
        seen.append((step, t))
        json.dumps(obs)
        assert len(obs["wheels"]) == 6 and len(obs["pose"]["orientation"]) == 4
        return follower(step, t, obs)

    from sim.kinds.rover.follower import PathFollower

    follower = PathFollower(LINE, flat)
    res = simulate(flat, build_terrain(flat), LINE, controller=spy)
    s = res.summary
    assert s["reached"] and s["ended"] == "reached the goal"
    assert [k for k, _ in seen] == list(range(len(seen)))  # once per control step, in order
    assert np.diff([t for _, t in seen]) == pytest.approx(0.05)
    assert len(res.records) == len(seen)
    rec = res.records[10]
    assert set(rec["wheels"]) == {"omega", "traction", "normal", "torque", "command", "contact"}
    track = np.array([r["position"] for r in res.records])
    assert np.abs(track[:, 1] - 4.0).max() < 0.05  # straight
    assert s["objectives"]["f4"] == pytest.approx(8.0, abs=0.6)
    assert s["relative_difference"]["f4"] == pytest.approx(0.0, abs=0.02)
    assert s["physics"]["wheel_off_ground_share"] == 0.0
    assert s["physics"]["max_torque"] <= flat.rover.max_wheel_torque + 1e-9


def test_climbing_the_ramp_agrees_with_the_quasi_static_model() -> None:
    cfg = rover(RAMP)
    res = simulate(cfg, build_terrain(cfg), LINE)
    s = res.summary
    assert s["reached"]
    # on the ramp (x in [5, 7]) the wheels pull the weight's share along the slope
    recs = [r for r in res.records if 5.2 < r["position"][0] < 6.8]
    mass = PathEvaluator(build_terrain(cfg), cfg).statics.mass
    slope = math.atan(0.6 / 4 * 1.5)  # smoothstep: steepest 1.5 x mean
    pull = np.mean([sum(r["wheels"]["traction"]) for r in recs])
    assert pull == pytest.approx(mass * G * math.sin(slope), rel=0.25)
    # the model at the recorded poses (measured: f2 -3.5 %, f3 +1.3 %); straight up, all of
    # f3 is the terrain's
    assert s["relative_difference"]["f2"] == pytest.approx(0.0, abs=0.08)
    assert s["relative_difference"]["f3"] == pytest.approx(0.0, abs=0.08)
    assert s["f3_parts"]["turning"] < 1e-6 * s["f3_parts"]["terrain"]
    assert sum(s["f3_parts"].values()) == pytest.approx(s["objectives"]["f3"])
    e = s["physics"]
    assert e["energy_gain"] == pytest.approx(mass * G * 0.6, rel=0.1)  # up 0.6 m
    assert 0.0 <= e["dissipated"] < e["motor_work"]


def test_steady_turn_matches_the_skid_model(flat) -> None:
    wide = rover(
        FLAT.replace("size: [12.0, 8.0]", "size: [14.0, 14.0]")
        .replace("start: [2.0, 4.0]", "start: [7.0, 3.0]")
        .replace("goal: [10.0, 4.0]", "goal: [7.0, 11.0]")
    )
    terrain = build_terrain(wide)
    path = np.array([[7.0, 3.0], [8.0, 3.0]])
    res = simulate(wide, terrain, path, controller=_hold([6.0, 7.5] * 3), duration=6.0)
    last = res.records[-20:]
    pos = np.array([r["position"][:2] for r in last])
    v = np.linalg.norm(np.diff(pos, axis=0), axis=1).mean() / 0.05
    yaw = np.unwrap([2 * math.atan2(r["orientation"][2], r["orientation"][3]) for r in last])
    kappa = np.diff(yaw).mean() / 0.05 / v
    T = np.mean([r["wheels"]["traction"] for r in last], axis=0)
    model = PathEvaluator(terrain, wide).model.stance(
        pos[-1:], np.array([[math.cos(yaw[-1]), math.sin(yaw[-1])]]), np.array([kappa])
    )
    assert kappa > 0.01
    assert np.allclose(T, model.T[0], rtol=0.1, atol=0.3), (T, model.T[0])


def test_bad_actions_are_refused(flat) -> None:
    with pytest.raises(ActionError, match="six finite"):
        simulate(flat, build_terrain(flat), LINE, controller=lambda k, t, o: {"wheels": [1.0]})
    with pytest.raises(ActionError, match="wheels"):
        simulate(flat, build_terrain(flat), LINE, controller=lambda k, t, o: [0.0] * 6)


def test_same_scenario_same_drive(flat) -> None:
    a = simulate(flat, build_terrain(flat), LINE, duration=3.0)
    b = simulate(flat, build_terrain(flat), LINE, duration=3.0)
    assert a.records == b.records
