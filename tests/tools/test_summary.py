"""The summary `cosim run` prints: it says what it lists, the best grasp by each objective,
how many grasps hold, what IPOPT did, and fits an 80-column terminal."""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from tools.cli import _render
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_the_grasp_summary_says_what_it_lists_and_fits_80_columns(tmp_path: Path) -> None:
    args = ["ga.population=30", "ga.generations=10", "refine.solutions=3", "verify.solutions=3"]
    env = dict(os.environ, COLUMNS="80")
    proc = subprocess.run(
        [sys.executable, "-m", "tools.cli", "run", "scenarios/grasp_force_triangle.yaml"]
        + ["--out", str(tmp_path / "run"), "--no-rerun"]
        + [a for s in args for a in ("--set", s)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert max(len(line) for line in text.splitlines()) <= 80, text
    # the title says what is listed, out of how many
    assert re.search(
        r"grasp_force_triangle \(seed 3\): 3 of \d+ solutions, refined and checked", text
    )
    for objective in ("triangle area", "force focus", "angle sum"):
        assert re.search(rf"best {objective} +│ #\d+: ", text), text
    assert re.search(r"Exudyn check +│ [0-3]/3 hold", text), text
    assert re.search(r"refinement +│ [0-3]/3 improved on their GA grasp", text), text
    assert "refinement by IPOPT" in text and "iterations" in text
    # every number in the first table is whole (no value cut across lines)
    first = text.split("refinement by IPOPT")[0]
    rows = [line for line in first.splitlines() if re.match(r"│ +\d+ │", line)]
    assert len(rows) == 3, first
    for row in rows:
        cells = [c.strip() for c in row.strip("│").split("│")]
        assert len(cells) == 7 and all(cells[:4]), row  # #, three objectives
        assert cells[4] in ("holds", "FAILS"), row
    # the verdict comes last; a failed one without --strict still exits 0 (checked above)
    fails = sum(row.split("│")[5].strip() == "FAILS" for row in rows)
    verdict = text.split("run folder:")[1].splitlines()
    head = next(line for line in verdict if line.startswith("verdict: "))
    if fails:
        assert head == f"verdict: FAILED ({fails} of 3 simulated solutions)", text
    else:
        assert head == "verdict: passed (physics confirmed 3 of 3 simulated solutions)", text


@pytest.mark.slow
def test_the_swarm_summary_fits_80_columns(tmp_path: Path) -> None:
    sets = ["ga.population=12", "ga.generations=4", "sim.duration=3"]
    run = run_scenario(
        ROOT / "scenarios/swarm_capture.yaml",
        RunOptions(out=tmp_path / "run", overrides=sets, rerun=False, plots=False),
    )
    buf = io.StringIO()
    console = Console(file=buf, width=80)
    for table in run.kind.summary(run.result):
        console.print(_render(table))
    text = buf.getvalue()
    assert max(len(line) for line in text.splitlines()) <= 80, text
    assert "swarm_capture (seed 2): the simulation" in text
    assert re.search(r"placement +│ #\d+ of \d+: capture quality", text), text
    assert re.search(r"max penetration +│ robot-object [\d.e-]+, robot-robot", text), text
