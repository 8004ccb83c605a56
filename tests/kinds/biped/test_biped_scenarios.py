"""Each shipped biped scenario end to end: its optimised step is feasible and the robot walks
it in Exudyn without falling (two steps here; the scenarios walk four)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.core.scenario import load_scenario
from sim.kinds.biped.exudyn_model import walk
from tools.biped_optimise import optimise_step

ROOT = Path(__file__).resolve().parents[3]
STEPS = [
    p for p in sorted((ROOT / "scenarios").glob("biped_*.yaml")) if "kind: biped\n" in p.read_text()
]  # one step each (biped_walk scenarios walk a planned path)
CASES = [(p, []) for p in STEPS] + [
    (ROOT / "scenarios" / "biped_slope.yaml", ["terrain.angle=-0.1"]),  # downhill
    (ROOT / "scenarios" / "biped_stairs.yaml", ["terrain.height=-0.04"]),  # downstairs
]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("path", "overrides"), CASES, ids=[p.stem + ("_down" if o else "") for p, o in CASES]
)
def test_scenario_step_is_feasible_and_walked(path: Path, overrides: list[str]) -> None:
    config = load_scenario(path, ["verify.steps=2", *overrides])
    step = optimise_step(config)
    assert step.feasible, step.decoded["violated"]
    assert step.work <= step.seed_work + 1e-9
    s = walk(config, step.P).summary
    assert not s["fell"]
    assert s["max_penetration"] < 5e-3
    assert abs(s["vertical_impulse_error"]) < 0.05
    assert s["distance"] == pytest.approx(s["planned_distance"], rel=0.25)
