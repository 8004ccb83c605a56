"""Determinism over every scenario: each one, run with a tiny budget, is reproduced exactly by
`cosim replay RUN --verify` (same scenario and seed: every solution and frame identical).
That --verify notices a difference is tested once, in test_run.py (a tampered result.json)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.conftest import every_scenario
from tools.cli import app


@pytest.mark.slow
@pytest.mark.parametrize("path", every_scenario())
def test_replay_verify_reproduces_every_scenario(path: Path, tiny_run) -> None:
    out = tiny_run(path)  # the shared run of tests/tools/test_run.py's contract test
    assert out.result["status"] == "ok"
    result = CliRunner().invoke(app, ["replay", str(out.run_dir), "--verify"])
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert result.exit_code == 0, result.stdout + result.stderr
    assert "identical" in result.stdout
