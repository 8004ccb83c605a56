"""Whole runs through the runner and the CLI, read back with the official readers."""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rerun.chunk import RrdReader

from bridge.mcap_read import inspect, read_attachment, read_frames
from tests.conftest import TINY, every_scenario, wait_until
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]


def _no_nan(value) -> None:
    if isinstance(value, float):
        assert math.isfinite(value)
    elif isinstance(value, dict):
        for v in value.values():
            _no_nan(v)
    elif isinstance(value, list):
        for v in value:
            _no_nan(v)


def cli(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tools.cli", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
        **kw,
    )


@pytest.mark.slow
@pytest.mark.parametrize("path", every_scenario())
def test_every_scenario_runs_with_a_tiny_budget(path: Path, tiny_run) -> None:
    out = tiny_run(path)
    run = out.run_dir
    assert run.is_dir() and not run.with_name(run.name + ".partial").exists()
    result = json.loads((run / "result.json").read_text())
    assert result["status"] == "ok"
    assert set(result) >= {"scenario", "kind", "seed", "version", "status", "solutions", "timing"}
    _no_nan(result)
    # the verdict: every simulated solution's check, named by index; each kind simulates one
    simulated = [i for i, s in enumerate(result["solutions"]) if s["verification"]]
    failed = [i for i in simulated if not result["solutions"][i]["verification"]["passed"]]
    assert simulated and result["verdict"]["checked"] == len(simulated)
    assert result["verdict"]["failed"] == failed and result["verdict"]["passed"] is (not failed)
    for i in failed:  # a failure says why, in the kind's words
        assert result["solutions"][i]["verification"]["reason"]
    # the objectives' names, senses and units, as the solutions hold them
    named = [o["name"] for o in result.get("objectives", [])]
    assert all(set(s["objectives"]) <= set(named) for s in result["solutions"] if s["objectives"])
    assert all(o["sense"] in ("min", "max") for o in result.get("objectives", []))
    stages = {s["stage"] for s in result["solutions"]}
    assert result["solutions"] and stages <= {"ga", "warm", "refined", "given", "single", "exact"}
    # every solution once; a refined one points at its GA seed
    keys = [json.dumps(s, sort_keys=True) for s in result["solutions"]]
    assert len(set(keys)) == len(keys)
    for s in result["solutions"]:
        if s["stage"] == "refined":
            assert result["solutions"][s["seed_solution"]]["stage"] in ("ga", "exact", "warm")
    for name in ("scenario.yaml", "recording.mcap", "recording.rrd"):
        assert (run / name).stat().st_size > 0
    pictures = {
        "grasp": ["pareto.png", "convergence.png", "grasps.png"],
        "swarm_capture": ["convergence.png", "arena.png"],
        "rover": ["pareto.png", "convergence.png", "terrain.png"],
        "biped": ["convergence.png", "gait.png"],
        "biped_walk": ["walk.png"],
    }.get(result["kind"], ["arena.png", "push.png"])
    for name in pictures:
        assert (run / name).read_bytes()[:4] == b"\x89PNG", name
    # the MCAP opens with the official reader and holds what DESIGN.md promises
    with open(run / "recording.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        schemas = {s.name for s in summary.schemas.values()}
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        attachments = {a.name for a in reader.iter_attachments()}
    kind = result["kind"]
    assert {f"/{kind}/state", "/optim/generation", "/optim/solutions", "/scene", "/log"} <= topics
    assert {"foxglove.SceneUpdate", "foxglove.Log", "cosim.Generation"} <= schemas
    assert meta["cosim"]["scenario"] == result["scenario"]
    assert meta["cosim"]["seed"] == str(result["seed"])
    assert {"scenario.yaml", "object.json"} <= attachments
    facts = json.loads(read_attachment(run / "recording.mcap", "object.json"))
    if kind == "rover":
        assert len(facts["terrain"]["extent"]) == 2 and facts["rocks"]
    elif kind == "biped":
        assert facts["robot"]["dof"] == 14
    elif kind == "biped_walk":
        assert facts["plan"]["steps"] >= 1 and facts["plan"]["path_length"] > 0
    else:
        assert len(facts["object"]["vertices"]) >= 3
    if kind not in ("grasp", "rover", "biped", "biped_walk"):
        assert facts["robot_radius"] > 0
    # the .rrd opens with rerun's reader, with both timelines
    chunks = list(RrdReader(str(run / "recording.rrd")).stream())
    paths = {c.entity_path for c in chunks}
    timelines = {t for c in chunks for t in c.timeline_names}
    assert {"sim_time", "generation"} <= timelines
    assert any(p.startswith("/world") for p in paths)
    assert any(p.startswith("/optim") for p in paths)


@pytest.mark.slow
@pytest.mark.xdist_group("grasp_form_rectangle")
def test_grasp_result_contract(tiny_run) -> None:
    r = tiny_run(ROOT / "scenarios/grasp_form_rectangle.yaml").result
    assert len(r["object"]["vertices"]) == 4 and len(r["object"]["centroid"]) == 2
    for s in r["solutions"]:
        assert set(s["objectives"]) == {"moment_sum", "angle_sum"}
        assert len(s["contacts"]) == 4
        for c in s["contacts"]:
            assert math.isclose(math.hypot(*c["normal"]), 1.0, rel_tol=1e-9)
    refined = [s for s in r["solutions"] if s["stage"] == "refined"]
    assert refined and refined[0]["verification"] is not None
    assert refined[0]["verification"]["max_displacement"] >= 0


@pytest.mark.slow
def test_same_seed_same_result(tmp_path: Path) -> None:
    a = run_scenario(
        ROOT / "scenarios/grasp_force_triangle.yaml",
        RunOptions(out=tmp_path / "a", overrides=TINY, rerun=False, plots=False),
    )
    b = run_scenario(
        ROOT / "scenarios/grasp_force_triangle.yaml",
        RunOptions(out=tmp_path / "b", overrides=TINY, rerun=False, plots=False),
    )
    ra = json.loads((a.run_dir / "result.json").read_text())
    rb = json.loads((b.run_dir / "result.json").read_text())
    assert ra.pop("timing") != {} and rb.pop("timing") != {}
    assert ra == rb
    c = run_scenario(
        ROOT / "scenarios/grasp_force_triangle.yaml",
        RunOptions(out=tmp_path / "c", overrides=TINY, seed=99, rerun=False, plots=False),
    )
    assert c.result["solutions"] != ra["solutions"]


@pytest.mark.slow
@pytest.mark.xdist_group("grasp_form_rectangle")
def test_replay_verify_and_replay_to_rerun(tmp_path: Path, tiny_run) -> None:
    run = tmp_path / "run"  # a copy of the shared run: this test tampers with it
    shutil.copytree(tiny_run(ROOT / "scenarios/grasp_form_rectangle.yaml").run_dir, run)
    ok = cli("replay", str(run), "--verify")
    assert ok.returncode == 0, ok.stderr
    assert "identical" in ok.stdout
    # tamper with the recorded result: --verify must notice
    result = json.loads((run / "result.json").read_text())
    result["solutions"][0]["objectives"]["moment_sum"] += 1e-6
    (run / "result.json").write_text(json.dumps(result))
    bad = cli("replay", str(run), "--verify")
    assert bad.returncode == 1 and "DIFFERENT" in bad.stderr
    rrd = tmp_path / "replay.rrd"
    rep = cli("replay", str(run / "recording.mcap"), "--out", str(rrd))
    assert rep.returncode == 0, rep.stderr
    assert sum(c.num_rows for c in RrdReader(str(rrd)).stream()) > 0
    shown = cli("inspect", str(run))
    assert shown.returncode == 0 and "/grasp/state" in shown.stdout and "complete" in shown.stdout


LONG_RUN = """
import sys
from tools.runner import RunOptions, run_scenario
def progress(stage, done, total):
    print(stage, done, flush=True)
run_scenario(sys.argv[1], RunOptions(out=sys.argv[2], rerun=False, plots=False,
             overrides=["ga.generations=3000", "ga.population=100"], progress=progress))
"""


def _start_long_run(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            LONG_RUN,
            str(ROOT / "scenarios/grasp_form_rectangle.yaml"),
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    return proc, out


def _read_until(proc: subprocess.Popen, generation: int) -> list[tuple[float, int]]:
    seen = []
    for line in proc.stdout:
        stage, done = line.split()
        if stage != "ga":
            continue  # e.g. the exact front's progress before the GA
        seen.append((time.monotonic(), int(done)))
        if int(done) >= generation:
            return seen
    raise AssertionError(proc.stderr.read())


@pytest.mark.slow
def test_sigint_leaves_a_readable_recording_and_a_partial_folder(tmp_path: Path) -> None:
    proc, out = _start_long_run(tmp_path)
    _read_until(proc, 150)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=180)  # generous: a loaded machine may take its time to wind down
    assert proc.returncode != 0
    partial = out.with_name("run.partial")
    assert partial.is_dir() and not out.exists()
    assert json.loads((partial / "result.json").read_text())["status"] == "interrupted"
    summary = inspect(partial / "recording.mcap")
    assert summary.complete
    gens = [f for f in read_frames(partial / "recording.mcap") if f.topic == "/optim/generation"]
    assert len(gens) >= 150


def _generations_on_disk(mcap: Path) -> int:
    """/optim/generation messages a recording being written holds so far."""
    try:
        summary = inspect(mcap)
    except (OSError, ValueError):  # not created yet, or nothing readable yet
        return 0
    return next((t.message_count for t in summary.topics if t.topic == "/optim/generation"), 0)


@pytest.mark.slow
def test_sigkill_keeps_what_was_flushed_while_running(tmp_path: Path) -> None:
    proc, out = _start_long_run(tmp_path)
    reported = _read_until(proc, 300)[-1][1]
    mcap = out.with_name("run.partial") / "recording.mcap"
    # the run flushes as it goes: the generations reported so far reach the disk while it is
    # still running (3000 generations: far from done) ...
    assert wait_until(lambda: _generations_on_disk(mcap) >= reported, 120)
    assert proc.poll() is None
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=120)
    # ... and survive the kill, in a file the non-seeking reader recovers
    summary = inspect(mcap)
    assert not summary.complete
    gens = next(t for t in summary.topics if t.topic == "/optim/generation")
    assert gens.message_count >= reported, (gens.message_count, reported)
    shown = cli("inspect", str(mcap))
    assert shown.returncode == 0 and "TRUNCATED" in shown.stdout and "recovered" in shown.stdout
