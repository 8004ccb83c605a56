"""The verdict of a real run through the CLI: result.json says whether physics confirmed the
plan, the summary prints it last, and `--strict` turns a failed check into exit 1."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.tools.test_run import cli

QUICK = [
    "--set",
    "ga.population=16",
    "--set",
    "ga.generations=6",
    "--set",
    "refine.solutions=1",
    "--set",
    "verify.solutions=2",
    "--no-rerun",
]
# a tolerance no elastic contact meets: every verified grasp moves more than 1 nm
IMPOSSIBLE = ["--set", "verify.disp_tol=1e-9", "--set", "verify.rot_tol=1e-9"]


def _run(tmp_path: Path, *extra: str):
    out = tmp_path / "run"
    done = cli("run", "scenarios/grasp_form_rectangle.yaml", "--out", str(out), *QUICK, *extra)
    return done, json.loads((out / "result.json").read_text())


@pytest.mark.slow
def test_a_grasp_that_holds_passes_and_strict_exits_0(tmp_path: Path) -> None:
    done, result = _run(tmp_path, "--strict")
    assert done.returncode == 0, done.stderr
    verdict = result["verdict"]
    checked = [i for i, s in enumerate(result["solutions"]) if s["verification"]]
    assert verdict == {"passed": True, "checked": len(checked), "failed": [], "why": []}
    assert checked
    assert done.stdout.rstrip().splitlines()[-1].startswith("verdict: passed")


@pytest.mark.slow
def test_a_failed_check_is_the_verdict_and_strict_exits_1(tmp_path: Path) -> None:
    done, result = _run(tmp_path, *IMPOSSIBLE, "--strict")
    assert done.returncode == 1, done.stdout + done.stderr
    verdict = result["verdict"]
    verified = [i for i, s in enumerate(result["solutions"]) if s["verification"]]
    assert verdict["passed"] is False
    assert verdict["failed"] == verified and verdict["checked"] == len(verified)
    for i in verified:
        v = result["solutions"][i]["verification"]
        assert v["passed"] is False and "does not hold" in v["reason"]
    lines = done.stdout.rstrip().splitlines()
    n = len(verified)
    head = lines.index(f"verdict: FAILED ({n} of {n} simulated solutions)")
    named = [line.split(":")[0] for line in lines[head + 1 :] if line.startswith("  #")]
    assert named == [f"  #{i}" for i in verified]
    assert all(line.startswith("  ") and len(line) <= 80 for line in lines[head + 1 :])
    # without --strict a failed verdict exits 0: test_summary.py's run (two grasps fail)
