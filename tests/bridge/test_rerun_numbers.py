"""One solution number everywhere: a real run's .rrd (read back with Rerun's own reader) and
MCAP name each solution by its index in result.json, and colour the simulated ones by the
outcome result.json gives them (the solution lane, the Pareto points)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest
from rerun.chunk import RrdReader

from bridge.mcap_read import read_frames
from bridge.rerun_optim import FAILED, PASSED
from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def _static(rrd: Path) -> dict[str, dict[str, Any]]:
    """The last static value of every component, by entity path."""
    out: dict[str, dict[str, Any]] = {}
    for chunk in RrdReader(rrd).stream():
        if chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                values = batch.column(name).to_pylist()
                out.setdefault(chunk.entity_path.strip("/"), {})[name] = values[-1]
    return out


def _log_lines(rrd: Path) -> list[str]:
    lines = []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.strip("/") == "log" and chunk.timeline_names:
            batch = chunk.to_record_batch()
            lines += [row[0] for row in batch.column("TextLog:text").to_pylist()]
    return lines


def _rgba(rgb: tuple[int, int, int], darker: bool = False) -> int:
    r, g, b = (round(c * 0.7) for c in rgb) if darker else rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def _check_run(run_dir: Path, lane: str, words: tuple[str, str]) -> None:
    result = json.loads((run_dir / "result.json").read_text())
    sols = result["solutions"]
    simulated = {i: s["verification"] for i, s in enumerate(sols) if s.get("verification")}
    assert simulated, "the run simulated nothing"
    static = _static(run_dir / "recording.rrd")

    # the solution lane: one state per simulated solution, named and coloured by its outcome
    config = static[lane]
    assert config["StateConfiguration:values"] == [str(i) for i in sorted(simulated)]
    for value, label, colour in zip(
        config["StateConfiguration:values"],
        config["StateConfiguration:labels"],
        config["StateConfiguration:colors"],
        strict=True,
    ):
        passed = simulated[int(value)]["passed"]
        assert label.endswith(f"{value} ({words[0] if passed else words[1]})"), label
        assert colour == _rgba(PASSED if passed else FAILED, int(value) % 2 == 1)

    # the log names the same solutions
    logged = {int(n) for line in _log_lines(run_dir / "recording.rrd") for n in
              re.findall(r"solution (\d+)", line)}  # fmt: skip
    assert logged == set(simulated)

    # every Pareto chart labels the simulated, refined and single solutions by their index
    charts = {p.rsplit("/", 1)[0] for p in static if re.match(r"optim/pareto/[^/]+/chart/", p)}
    assert charts
    for chart in charts:
        labels: dict[str, list[str]] = {}
        for layer in ("passed", "failed", "simulated", "refined", "single"):
            labels[layer] = static.get(f"{chart}/{layer}", {}).get("Points2D:labels") or []
        shown = [int(t.split()[0][1:]) for layer in ("passed", "failed") for t in labels[layer]]
        assert sorted(shown) == sorted(simulated)
        for text in labels["passed"] + labels["failed"]:
            i = int(text.split()[0][1:])
            assert text == f"#{i} {words[0] if simulated[i]['passed'] else words[1]}"
        for layer in ("refined", "single"):
            want = [
                f"#{i}"
                for i, s in enumerate(sols)
                if s["stage"] == layer and i not in simulated and s["feasible"]
            ]
            assert labels[layer] == want, (chart, layer)

    # the MCAP's solution batches say where they start in result.json, and match it there
    frames = [f for f in read_frames(run_dir / "recording.mcap") if f.topic == "/optim/solutions"]
    assert frames
    for frame in frames:
        first = frame.data["first"]
        for k, sol in enumerate(frame.data["solutions"]):
            assert sol["objectives"] == sols[first + k]["objectives"]
            assert sol["stage"] == sols[first + k]["stage"]
    outcomes = [f for f in read_frames(run_dir / "recording.mcap") if f.topic == "/verification"]
    assert {f.data["solution"]: f.data["passed"] for f in outcomes} == {
        i: v["passed"] for i, v in simulated.items()
    }


def test_grasp_numbers_and_outcomes_agree(tiny_run):
    outcome = tiny_run(ROOT / "scenarios" / "grasp_form_rectangle.yaml")
    _check_run(Path(outcome.run_dir), "grasp/state/solution", ("held", "slipped"))


def test_rover_numbers_and_outcomes_agree(tiny_run):
    outcome = tiny_run(ROOT / "scenarios" / "rover_hills.yaml")
    _check_run(Path(outcome.run_dir), "rover/state/solution", ("reached the goal", "failed"))
