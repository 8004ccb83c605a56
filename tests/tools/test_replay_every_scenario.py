"""Determinism over every scenario: each one, run with a tiny budget, is reproduced exactly by
`cosim replay RUN --verify` (same scenario and seed: every solution and frame identical).
That --verify notices a difference is tested once, in test_run.py (a tampered result.json)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from sim.core import registry
from sim.core.scenario import load_scenario
from tools.cli import app
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
TINY = ["ga.population=12", "ga.generations=3", "refine.solutions=1", "verify.solutions=1"]


def tiny(path: Path) -> list[str]:
    """A tiny budget, and each kind's own quick settings (its KindSpec's smoke overrides)."""
    return TINY + list(registry.spec(load_scenario(path).kind).smoke)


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
