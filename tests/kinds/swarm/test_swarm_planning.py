"""Projective path planning against a plain go-to-goal law, head on into a moving obstacle
(real Exudyn runs, well under a second each)."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.swarm.diffdrive import DiffDrive
from sim.kinds.swarm.motion import object_motion, orbit
from sim.kinds.swarm.planning import ProjectiveController
from sim.kinds.swarm.world import Obstacle, World, WorldState

# one robot from (-2, 0) to (2, 0); an obstacle disc comes the other way along the top of a
# large circle (it starts at (0.5, 0) heading -x); the object stands far away
SCENARIO = """\
name: headon
kind: swarm_capture
arena: {width: 40, height: 40}
object:
  shape: {shape: rectangle, width: 0.4, height: 0.4}
  start: [5.0, 5.0, 0.0]
robots: {min: 4, max: 4, radius: 0.1}
obstacles:
  - {radius: 0.3, center: [0.5, -8.0], orbit: 8.0, speed: 0.15, phase: 1.5707963267948966}
"""
START = np.array([-2.0, 0.0, 0.0])
GOAL = np.array([2.0, 0.0])


@cache
def drive_to_goal(avoid: bool) -> tuple[float, float, bool, int]:
    """(smallest robot-obstacle gap, time, goal reached, avoidance events)."""
    cfg = parse_scenario(SCENARIO)
    drive = DiffDrive.from_config(cfg.robots)
    ob = cfg.obstacles[0]
    obstacles = [
        Obstacle(ob.radius, ob.mass, orbit(np.array(ob.center), ob.orbit, ob.speed, ob.phase))
    ]
    world = World(
        cfg.object.vertices,
        cfg.object,
        object_motion(cfg),
        drive,
        START[None],
        obstacles,
        cfg.sim,
        21.0,
    )
    ctrl = ProjectiveController(drive, cfg.planning, cfg.object.vertices, avoid=avoid)
    out = {"gap": np.inf, "t": 0.0, "reached": False}

    def on_control(s: WorldState) -> bool:
        world.drive_obstacles(s.t, s.obstacles)
        gap = float(np.linalg.norm(s.robots[0, :2] - s.obstacles[0]) - drive.radius - ob.radius)
        out["gap"] = min(out["gap"], gap)
        out["t"] = s.t
        if np.linalg.norm(s.robots[0, :2] - GOAL) < 0.05:
            out["reached"] = True
            return False
        task = {"mode": "go", "target": GOAL.tolist(), "target_velocity": [0.0, 0.0], "speed": 0.0}
        obs = {
            "t": s.t,
            "dt": world.dt,
            "robots": {
                "r0": {
                    "pose": s.robots[0].tolist(),
                    "velocity": s.robots_v[0].tolist(),
                    "task": task,
                }
            },
            "object": {"pose": s.object.tolist(), "velocity": s.object_v.tolist()},
            "obstacles": [
                {
                    "position": s.obstacles[0].tolist(),
                    "velocity": s.obstacles_v[0].tolist(),
                    "radius": ob.radius,
                }
            ],
        }
        w1, w2 = ctrl(0, s.t, obs)["r0"]
        world.set_wheels(0, w1, w2, float(s.robots[0, 2]))
        return True

    world.run(30.0, on_control)
    return out["gap"], out["t"], out["reached"], ctrl.avoidances


def test_plain_go_to_goal_hits_the_obstacle():
    gap, _, _, events = drive_to_goal(avoid=False)
    assert events == 0
    assert gap < 0.0  # the discs touched (penalty contact engaged)


def test_projective_planning_avoids_it_and_arrives():
    gap, t, reached, events = drive_to_goal(avoid=True)
    assert events > 0
    assert gap > 0.02  # never closer than two centimetres
    assert reached and t < 20.0


def test_controller_is_deterministic():
    drive_to_goal.cache_clear()
    a = drive_to_goal(avoid=True)
    drive_to_goal.cache_clear()
    assert drive_to_goal(avoid=True) == a


@pytest.mark.parametrize("angle", [0.0, 1.0, -2.5])
def test_wheel_speeds_respect_the_limit(angle):
    cfg = parse_scenario(SCENARIO)
    drive = DiffDrive.from_config(cfg.robots)
    w1, w2 = drive.track(angle, np.array([3.0, 0.5]))
    assert max(abs(w1), abs(w2)) <= drive.max_wheel_speed + 1e-12
    v, yaw = drive.body_speeds(*drive.wheel_speeds(0.2, 0.5))
    assert v == pytest.approx(0.2) and yaw == pytest.approx(0.5)
