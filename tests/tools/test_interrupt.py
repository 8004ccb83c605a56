"""Ctrl-C at many moments of real `cosim run` processes: every one ends interrupted.

Each run is started in a pseudo-terminal (as a user starts it: rich draws its progress bars,
with their refresh thread), the test waits until the stage's bar appears, waits a random
delay within the stage and sends SIGINT. Every run must exit 130 with `"status":
"interrupted"` in the `.partial` folder's result.json, a complete MCAP recording that reads
back, and a readable .rrd. Before the fix about one run in six that was interrupted while
Exudyn simulated ended as a failed run ("DYNAMIC SOLVER FAILED", SystemError, ModelError).
"""

from __future__ import annotations

import json
import os
import pty
import random
import re
import select
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.mcap_read import inspect, read_frames
from sim.core import registry

ROOT = Path(__file__).resolve().parents[2]
_ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
AT_ONCE = 3  # processes at a time


@dataclass
class Outcome:
    stage: str
    delay: float
    returncode: int | None
    status: str | None
    problems: list[str]
    late: bool  # the run had completed before the signal arrived


def _reader(fd: int, buf: list[str], changed: threading.Condition) -> None:
    while True:
        try:
            ready, _, _ = select.select([fd], [], [], 0.2)
            if not ready:
                continue
            chunk = os.read(fd, 65536)
        except OSError:  # the child closed the terminal
            chunk = b""
        with changed:
            if not chunk:
                buf.append("\0")  # end of output
                changed.notify_all()
                return
            buf.append(_ANSI.sub("", chunk.decode("utf-8", "replace")))
            changed.notify_all()


def _interrupt(scenario: str, sets: list[str], stage: str, delay: float, out: Path) -> Outcome:
    """Run `cosim run` in a pty, SIGINT `delay` s after the `stage` bar appears."""
    master, slave = pty.openpty()
    env = dict(os.environ, COLUMNS="100")
    cmd = [sys.executable, "-m", "tools.cli", "run", scenario, "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdin=slave, stdout=slave, stderr=slave)
    os.close(slave)
    buf: list[str] = []
    changed = threading.Condition()
    reader = threading.Thread(target=_reader, args=(master, buf, changed), daemon=True)
    reader.start()
    bar = re.compile(rf"(^|[\r\n ]){re.escape(stage)} +[━╸╺]")
    problems: list[str] = []
    with changed:
        seen = changed.wait_for(lambda: bar.search("".join(buf)) or "\0" in buf, timeout=300)
    if not seen or "\0" in buf:
        problems.append(f"the {stage} stage never showed")
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=300)  # generous: a loaded machine; a stuck run still fails
    except subprocess.TimeoutExpired:
        proc.kill()
        problems.append("did not end within 300 s of SIGINT")
    reader.join(timeout=120)
    os.close(master)
    text = "".join(buf)
    partial = out.with_name(out.name + ".partial")
    # the run had completed (its folder final) when the signal came: exit 0, or 130 when it
    # came while the summary printed (the record stage can now end within milliseconds)
    late = proc.returncode in (0, 130) and out.is_dir()
    status = None
    if late:
        return Outcome(stage, delay, proc.returncode, "ok", [], True)
    if proc.returncode != 130:
        problems.append(f"rc {proc.returncode}: {text[-600:]}")
    if "Traceback" in text or "FAILED" in text:
        problems.append(f"output: {text[-600:]}")
    try:
        status = json.loads((partial / "result.json").read_text())["status"]
        if status != "interrupted":
            problems.append(f"status {status}")
        mcap = partial / "recording.mcap"
        if not inspect(mcap).complete:
            problems.append("recording.mcap not finished")
        if not any(f.topic == "/views" for f in read_frames(mcap)):
            problems.append("recording.mcap holds no frames")
        rows = sum(c.num_rows for c in RrdReader(str(partial / "recording.rrd")).stream())
        if rows == 0:
            problems.append("recording.rrd is empty")
    except Exception as exc:  # what is missing or unreadable is the finding
        problems.append(f"{type(exc).__name__}: {exc}")
    return Outcome(stage, delay, proc.returncode, status, problems, False)


def _smoke(kind: str) -> list[str]:
    """The kind's quick settings: every stage still runs, each for less time (the signal
    lands within a stage all the same: the test waits for the stage's bar first)."""
    return list(registry.spec(kind).smoke)


def _campaign(tmp_path: Path, scenario: str, sets: list[str], plan: list[tuple]):
    """`plan`: (stage, longest delay[, settings of that run instead of `sets`])."""
    rng = random.Random(8)
    jobs = [
        (item[0], rng.uniform(0.0, item[1]), tmp_path / f"run{i}-{item[0]}", *item[2:])
        for i, item in enumerate(plan)
    ]

    def one(job: tuple) -> Outcome:
        stage, delay, out, *own = job
        return _interrupt(scenario, own[0] if own else sets, stage, delay, out)

    with ThreadPoolExecutor(AT_ONCE) as pool:
        outcomes = list(pool.map(one, jobs))
    counts: dict[str, str] = {}
    for o in outcomes:
        counts.setdefault(o.stage, "")
        counts[o.stage] += "L" if o.late else ("." if not o.problems else "F")
    print("ctrl-c outcomes per stage (. interrupted, F failed, L too late):", counts)
    bad = [o for o in outcomes if o.problems]
    assert not bad, "\n".join(f"{o.stage} +{o.delay:.2f} s: {o.problems}" for o in bad)
    late = [o for o in outcomes if o.late]
    assert len(late) <= 1, f"{len(late)} signals came after the run had completed: {late}"


@pytest.mark.slow
def test_ctrl_c_interrupts_a_grasp_run_at_any_stage(tmp_path: Path) -> None:
    plan = [
        ("ga", 0.6, ["ga.generations=60"]),  # a GA long enough to land in
        ("refine", 0.1),
        ("verify", 0.6),
        ("plots", 0.3),
        ("record", 0.0),
    ]
    _campaign(tmp_path, "scenarios/grasp_form_rectangle.yaml", ["ga.generations=8"], plan)


@pytest.mark.slow
def test_ctrl_c_interrupts_a_swarm_run_at_any_stage(tmp_path: Path) -> None:
    plan = [
        ("ga", 0.3),
        ("simulate", 0.5),
        ("simulate", 2.5),
        ("plots", 0.3),
        ("record", 0.0),
    ]
    _campaign(tmp_path, "scenarios/push_to_goal.yaml", _smoke("push"), plan)


@pytest.mark.slow
def test_ctrl_c_interrupts_a_rover_run_at_any_stage(tmp_path: Path) -> None:
    """The rover's stages: its GA, the path refinement, the lecture's single-objective GAs,
    the Exudyn drive on the terrain mesh, the pictures."""
    plan = [("ga", 0.3), ("refine", 1.0), ("single", 1.0), ("drive", 1.5), ("plots", 0.5)]
    _campaign(tmp_path, "scenarios/rover_hills.yaml", _smoke("rover"), plan)


@pytest.mark.slow
def test_ctrl_c_interrupts_a_biped_run_at_any_stage(tmp_path: Path) -> None:
    """The biped's stages: the GA over P, IPOPT, the walk in Exudyn, the pictures."""
    plan = [("ga", 0.3), ("refine", 1.0), ("walk", 2.0), ("plots", 0.5)]
    _campaign(tmp_path, "scenarios/biped_flat.yaml", _smoke("biped"), plan)
