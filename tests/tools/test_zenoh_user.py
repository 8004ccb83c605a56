"""What a user of the Zenoh commands needs: a run that waits for its recorder on a known
port, recorders and viewers that say when runs start and end, and bags that keep the
scenario (announced when the run starts, asked for by a recorder that joins late), so
`cosim replay --verify` works on a bag."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from bridge import zenoh_wire
from bridge.mcap_read import read_attachments, read_metadata
from bridge.zenoh_record import ZenohRecorder
from bridge.zenoh_session import free_port, open_client, open_router
from bridge.zenoh_sink import ZenohSink
from tests.conftest import wait_routed, wait_until
from tools import synthetic
from tools.viewer import view

ROOT = Path(__file__).resolve().parents[2]
COSIM = [sys.executable, "-m", "tools.cli"]
SMALL = ["ga.population=16", "ga.generations=4", "refine.solutions=1", "verify.solutions=1"]


def start(*args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [*COSIM, *args],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def read_until(proc: subprocess.Popen, needle: str, seen: list[str], timeout_s: float = 60) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        seen.append(line)
        if needle in line:
            return line
        if not line and proc.poll() is not None:
            break
    raise AssertionError(f"no {needle!r} in {''.join(seen)}")


@pytest.mark.slow
def test_a_run_waits_for_its_recorder_and_the_bag_verifies(tmp_path: Path) -> None:
    port = free_port()
    run_dir, bag = tmp_path / "run", tmp_path / "bag.mcap"
    sets = [f"--set={s}" for s in SMALL]
    run = start(
        "run", "scenarios/grasp_form_rectangle.yaml", "--out", str(run_dir), "--no-rerun",
        "--zenoh", f"embedded:{port}", "--wait-subscribers", "60", *sets,
    )  # fmt: skip
    run_log: list[str] = []
    read_until(run, f"embedded router listening on tcp/127.0.0.1:{port}", run_log)
    read_until(run, "waiting up to 60 s for a subscriber", run_log)
    rec = start("record", "--connect", f"tcp/127.0.0.1:{port}", "--out", str(bag))
    rec_log: list[str] = []
    started = read_until(rec, "started", rec_log)
    run_id = started.split()[1]
    read_until(run, "a subscriber is listening; starting", run_log)
    _, err = run.communicate(timeout=120)
    assert run.returncode == 0, "".join(run_log) + err
    ended = read_until(rec, f"run {run_id} ended", rec_log)
    assert "frames recorded" in ended
    rec.send_signal(signal.SIGINT)
    _, rec_err = rec.communicate(timeout=120)
    assert rec.returncode == 0, rec_err
    assert "with object.json, scenario.yaml" in rec_err

    own = read_attachments(run_dir / "recording.mcap")
    assert read_attachments(bag) == own  # the scenario and the kind's facts
    meta, mine = read_metadata(bag), read_metadata(run_dir / "recording.mcap")
    assert meta["source"] == "zenoh" and meta["run_id"] == run_id == mine["run_id"]
    for key in ("scenario", "kind", "seed", "version"):
        assert meta[key] == mine[key], key
    verified = subprocess.run(
        [*COSIM, "replay", str(bag), "--verify"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert verified.returncode == 0 and "identical" in verified.stdout, verified.stderr


def test_a_recorder_that_joins_late_asks_the_run_for_its_scenario(tmp_path: Path) -> None:
    router = open_router()
    run_side, rec_side = open_client(router.endpoint), open_client(router.endpoint)
    try:
        sink = ZenohSink(run_side.session, "late-run")
        sink.announce({"scenario": "s", "seed": "3"}, {"scenario.yaml": b"name: s\n"})
        bag = tmp_path / "late.mcap"
        recorder = ZenohRecorder(rec_side.session, bag)  # after the announcement
        assert wait_routed(run_side.session, "cosim/late-run/grasp/state")
        for n in range(20):
            sink.write(synthetic.state(n))
        assert wait_until(lambda: recorder.attachments == ["scenario.yaml"])
        recorder.close()
        sink.close()
    finally:
        run_side.close()
        rec_side.close()
        router.close()
    assert read_attachments(bag) == {"scenario.yaml": b"name: s\n"}
    meta = read_metadata(bag)
    assert meta["seed"] == "3" and meta["run_id"] == "late-run" and meta["source"] == "zenoh"


def test_the_viewer_says_when_a_run_starts_and_ends(tmp_path: Path) -> None:
    router = open_router()
    run_side = open_client(router.endpoint)
    said: list[str] = []
    stop, ready = threading.Event(), threading.Event()
    viewer = threading.Thread(
        target=view,
        args=(router.endpoint,),
        kwargs=dict(save=tmp_path / "live.rrd", stop=stop, ready=ready, say=said.append),
    )
    viewer.start()
    try:
        assert ready.wait(120)
        sink = ZenohSink(run_side.session, "shown-run")
        for n in range(5):
            sink.write(synthetic.state(n))
        deadline = time.monotonic() + 60  # generous: a loaded machine
        while time.monotonic() < deadline and "run shown-run started" not in said:
            time.sleep(0.05)
        sink.close()
        while time.monotonic() < deadline and not any(
            s.startswith("run shown-run ended") for s in said
        ):
            time.sleep(0.05)
    finally:
        stop.set()
        viewer.join(60)
        run_side.close()
        router.close()
    assert said[0] == "run shown-run started", said
    assert any(s.startswith("run shown-run ended") for s in said), said
    assert zenoh_wire.split_key("cosim/@run/x/scenario.yaml") is None  # facts are no frames
