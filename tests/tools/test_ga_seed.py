"""`ga.seed` seeds the GA alone: the scenario seed still makes the world (a terrain, an
object), so one world can be searched with several GA seeds."""

from __future__ import annotations

from pathlib import Path

import pytest

from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]
QUICK = ["ga.population=12", "ga.generations=4", "refine.solutions=0", "verify.solutions=0"]


def _solutions(tmp_path: Path, name: str, *sets: str) -> list[dict]:
    options = RunOptions(
        out=tmp_path / name, overrides=[*QUICK, *sets], mcap=False, rerun=False, plots=False
    )
    return run_scenario(ROOT / "scenarios/grasp_form_rectangle.yaml", options).result["solutions"]


@pytest.mark.slow
def test_ga_seed_replaces_the_scenario_seed_in_the_ga_only(tmp_path: Path) -> None:
    """The rectangle does not depend on the seed: seed 1 with ga.seed 7 is the run of seed 7."""
    own = _solutions(tmp_path, "own", "seed=1", "ga.front_quality=false")
    other = _solutions(tmp_path, "other", "seed=1", "ga.seed=7", "ga.front_quality=false")
    seven = _solutions(tmp_path, "seven", "seed=7", "ga.front_quality=false")
    assert other == seven and other != own
