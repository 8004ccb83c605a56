"""biped_rough walked end to end through the runner, one run for every check: each step's NLP
solved on its own is feasible at the 15 mm ZMP margin (one NLP of all steps was not), the
footsteps' midpoints follow the fast-marching path, the steering keeps the walked stance feet
near the planned footholds, and the walk ends on its feet within 0.25 m of the goal."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.runner import RunOptions, run_scenario

ROUGH = Path(__file__).resolve().parents[3] / "scenarios" / "biped_rough.yaml"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def rough(tmp_path_factory):
    out = run_scenario(
        ROUGH, RunOptions(out=tmp_path_factory.mktemp("rough") / "run", rerun=False, plots=False)
    )
    walked = next(s for s in out.result["solutions"] if s.get("verification"))
    return out.result, walked, walked["verification"]


def test_every_step_refined_on_its_own_is_feasible(rough):
    result, walked, _ = rough
    assert walked["stage"] == "refined" and walked["feasible"]
    assert walked["feasible_steps"] == len(walked["steps"]) == result["plan"]["steps"]
    assert walked["constraints"]["zmp"] <= 0.0


def test_the_footsteps_follow_the_path_planned_and_walked(rough):
    result, _, v = rough
    assert result["plan"]["midpoint_deviation_mean"] <= 0.05
    # walked: 0.050 m mean with the steering, 0.125 m without it (it drifts off the plan)
    assert v["walked_midpoint_deviation_mean"] <= 0.07
    assert result["plan"]["steps_outside_dataset"] == []


def test_the_walk_reaches_the_goal_on_its_feet(rough):
    _, _, v = rough
    assert not v["fell"] and v["steps_walked"] == v["steps"]
    assert v["final_distance_to_goal"] <= 0.25
    assert v["steering"]["stance_error_mean"] <= 0.08
    assert len(v["steering"]["steps"]) == v["steps"] - 1
    assert v["energy"]["residual_share"] <= 0.05
