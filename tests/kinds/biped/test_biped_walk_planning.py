"""The biped_walk kind's planner: located errors for an enclosed goal and a start on an
obstacle, the wavefront crossing the ditch where it is narrow, footholds on steppable ground,
and the footstep recurrence equal to the walk's own plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.core.scenario import ScenarioError, load_scenario
from sim.kinds.biped.walk import footsteps as fs
from sim.kinds.biped.walk import terrain as walk_terrain

ROOT = Path(__file__).resolve().parents[3]
DITCH = ROOT / "scenarios" / "biped_ditch.yaml"


def test_an_enclosed_goal_and_a_start_on_an_obstacle_are_located():
    ring = (
        "terrain.ditches=[{points: [[2.2, 0.9], [2.8, 0.9], [2.8, 1.5], [2.2, 1.5], [2.2, 0.9]],"
        " width: [0.3, 0.3, 0.3, 0.3, 0.3], depth: [0.4, 0.4, 0.4, 0.4, 0.4]}]"
    )
    with pytest.raises(ScenarioError) as err:
        load_scenario(DITCH, [ring])
    (issue,) = err.value.issues
    assert issue.field == "goal" and "cannot be reached" in issue.message
    with pytest.raises(ScenarioError) as err:
        load_scenario(DITCH, ["start=[1.5, 1.5]"])
    (issue,) = err.value.issues
    assert issue.field == "start" and "obstacle" in issue.message
    assert issue.file == "--set start=[1.5, 1.5]"


def test_the_wave_crosses_the_ditch_where_it_is_narrow_and_feet_avoid_it():
    cfg = load_scenario(DITCH)
    g = walk_terrain.build(cfg)
    T = fs.arrival_time(g, cfg)
    path = fs.descend(T, g, cfg.start, cfg.goal, cfg.footsteps.goal_tol / 2)
    t = np.ma.filled(T, np.nan)
    # the arrival time falls along the path, which crosses x = 1.5 at the crack (y 0.55..1.05)
    along = np.array([t[g.cell(p)] for p in path])
    assert np.all(np.diff(along[np.isfinite(along)]) <= 1e-9 + 0.02 * np.nanmax(along))
    crossing = path[np.argmin(np.abs(path[:, 0] - 1.47))]
    assert 0.55 < crossing[1] < 1.05
    plan = fs.plan_footsteps(g, cfg, path)
    for s in plan.steps:
        assert fs.sole_ok(g, cfg.robot.foot, s.landing, cfg.footsteps.sole_tol) == ""
        assert cfg.footsteps.min_step <= s.length <= cfg.footsteps.max_step
        assert abs(s.turn) <= cfg.footsteps.max_turn + 1e-12
    assert max(s.length for s in plan.steps) > 0.22  # one long step over the crack
    end = np.array(plan.steps[-1].landing[:2])
    assert np.linalg.norm(end - np.asarray(cfg.goal)) < 0.35


@pytest.mark.slow
def test_the_footstep_recurrence_is_the_walks_plan():
    from sim.kinds.biped.exudyn_model import make_walk_plan
    from sim.kinds.biped.walk.kind import WalkKind

    kind = WalkKind(load_scenario(DITCH))
    steps = kind.footsteps.steps
    Ps = list(kind.problem.learned)
    start = kind.footsteps.start_pose
    plan = make_walk_plan(kind.step_configs, Ps, 0.01, np.array(start[:3]), start[3])
    landed = np.array([f["sole"][:2] for f in plan.footholds[2:]])
    planned = np.array([s.landing[:2] for s in steps])
    np.testing.assert_allclose(landed, planned, atol=1e-9)
    np.testing.assert_allclose(
        [f["yaw"] for f in plan.footholds[2:]], [s.landing[3] for s in steps], atol=1e-9
    )
    # the joints are continuous where steps meet (the blend)
    jump = np.abs(np.diff(plan.q, axis=0)).max()
    assert jump < 0.1
