"""Determinism over every scenario: each one, run with a tiny budget, is reproduced exactly by
`cosim replay RUN --verify` (same scenario and seed: every solution and frame identical).
That --verify notices a difference is tested once, in test_run.py (a tampered result.json)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from sim.scenario import load_scenario
from tools.cli import app
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
TINY = ["ga.population=12", "ga.generations=3", "refine.solutions=1", "verify.solutions=1"]
SHORT_SIM = ["sim.duration=2"]  # the swarm kinds: 2 s of simulated time


def tiny(path: Path) -> list[str]:
    kind = load_scenario(path).kind
    return TINY + ([] if kind == "grasp" else SHORT_SIM)


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_replay_verify_reproduces_every_scenario(path: Path, tmp_path: Path) -> None:
    out = run_scenario(
        path, RunOptions(out=tmp_path / "run", overrides=tiny(path), rerun=False, plots=False)
    )
    assert out.result["status"] == "ok"
    result = CliRunner().invoke(app, ["replay", str(out.run_dir), "--verify"])
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert result.exit_code == 0, result.stdout + result.stderr
    assert "identical" in result.stdout
