"""The Zenoh commands as a user runs them: `cosim serve`, `cosim record`, `cosim run --zenoh`,
`cosim replay --to zenoh`, each a real process on loopback."""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.mcap_read import is_complete, read_frames, read_metadata
from bridge.zenoh_session import ZenohSessionError, free_port, open_client
from bridge.zenoh_sink import ZenohSink
from bridge.zenoh_wire import frame_from_sample
from sim.core.frames import Frame
from tests.conftest import wait_routed, wait_until
from tools import synthetic

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["ga.population=20", "ga.generations=10", "refine.solutions=1", "verify.solutions=1"]
COSIM = [sys.executable, "-m", "tools.cli"]


def start(*args: str, cwd: Path = ROOT) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [*COSIM, *args], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def cosim(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*COSIM, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


def wait_for_router(endpoint: str, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            open_client(endpoint).close()
            return
        except ZenohSessionError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> tuple[str, str]:
    if proc.poll() is None:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=180)  # generous: exit may be slow on a loaded machine
    return out, err


def wait_for_file_text(proc: subprocess.Popen, needle: str, timeout_s: float = 120.0) -> None:
    """Read the process's stderr until a line contains `needle` (the recorder says when it is
    subscribed)."""
    deadline = time.monotonic() + timeout_s
    assert proc.stderr is not None
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if needle in line:
            return
        if not line and proc.poll() is not None:
            raise AssertionError(f"process ended before saying {needle!r}")
    raise AssertionError(f"no {needle!r} within {timeout_s} s")


SENTINEL = "/test/sentinel"


def per_topic(frames) -> dict[str, list]:
    out: dict[str, list] = defaultdict(list)
    for f in frames:
        if f.topic != SENTINEL:
            out[f.topic].append((f.schema, f.log_time_ns, f.data))
    return dict(out)


def subscribed(endpoint: str) -> None:
    """Wait until the router has a subscriber for run frames (the one just started)."""
    probe = open_client(endpoint)
    try:
        assert wait_routed(probe.session, "cosim/probe/x", 60)
    finally:
        probe.close()


def run_frames_in(path: Path) -> int:
    """Run frames (not sentinels) a recording being written holds so far."""
    try:
        return sum(f.topic != SENTINEL for f in read_frames(path, allow_truncated=True))
    except (OSError, ValueError):  # not created yet, or nothing readable yet
        return 0


def drain(bag: Path, own: Path, endpoint: str, want: int | None = None) -> None:
    """Wait until the recorder writing `bag` holds `want` frames (default: every frame of the
    run recorded in `own`).

    The recorder flushes its MCAP only when a frame arrives, so sentinel frames of the same
    run (on a topic of their own, left out of the comparisons) keep it writing while the
    file is polled; then the recorder can be stopped without losing the run's last frames."""
    run_id = read_metadata(own)["run_id"]
    if want is None:
        want = sum(1 for _ in read_frames(own))
    timeout_s = 120.0
    client = open_client(endpoint)
    deadline = time.monotonic() + timeout_s
    try:
        with ZenohSink(client.session, run_id, liveliness=False) as sink:
            for i in itertools.count():
                sink.write(Frame(SENTINEL, "cosim.State", i, synthetic.state(i).data))
                if run_frames_in(bag) >= want:
                    return
                assert time.monotonic() < deadline, f"{bag} never held the {want} frames"
                time.sleep(0.05)  # polling interval, not synchronisation
    finally:
        client.close()


@pytest.fixture
def server(tmp_path: Path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc = start("serve", "--listen", endpoint, "--runs-dir", str(tmp_path / "served"))
    try:
        wait_for_router(endpoint)
        yield endpoint
    finally:
        stop(proc, signal.SIGTERM)


@pytest.mark.slow
def test_recording_a_run_over_zenoh_equals_its_own_mcap_and_replay_too(server, tmp_path):
    bag = tmp_path / "bag.mcap"
    rec = start("record", "--connect", server, "--out", str(bag))
    wait_for_file_text(rec, "recording")
    subscribed(server)  # the recorder is the only subscriber so far: it gets every frame
    live = tmp_path / "live.rrd"
    viewer = start("view", "--connect", server, "--save", str(live))
    wait_for_file_text(viewer, "viewing")  # (the viewer needs only some of the frames)
    run_dir = tmp_path / "run"
    args = ["scenarios/grasp_form_rectangle.yaml", "--out", str(run_dir), "--zenoh", server]
    done = cosim("run", *args, *[f"--set={s}" for s in SMALL])
    assert done.returncode == 0, done.stderr
    drain(bag, run_dir / "recording.mcap", server)
    stop(rec)
    _, view_err = stop(viewer)
    assert "frames)" in view_err, view_err
    chunks = list(RrdReader(str(live)).stream())
    assert {"sim_time", "generation"} <= {t for c in chunks for t in c.timeline_names}
    assert is_complete(bag)
    done = cosim("replay", str(bag), "--verify")  # the bag keeps the scenario: re-run it
    assert done.returncode == 0 and "identical" in done.stdout, done.stderr
    own = per_topic(read_frames(run_dir / "recording.mcap"))
    got = per_topic(read_frames(bag))
    assert set(got) == set(own)
    for topic in own:
        assert got[topic] == own[topic], topic  # same messages, same order per topic

    # replay the run's MCAP onto Zenoh (fast) and record it again
    bag2 = tmp_path / "bag2.mcap"
    rec2 = start("record", "--connect", server, "--out", str(bag2))
    wait_for_file_text(rec2, "recording")
    subscribed(server)  # the first recorder is gone: this is the second one
    done = cosim("replay", str(run_dir), "--to", "zenoh", "--connect", server, "--speed", "50")
    assert done.returncode == 0, done.stderr
    drain(bag2, run_dir / "recording.mcap", server)
    stop(rec2)
    assert per_topic(read_frames(bag2)) == own


@pytest.mark.slow
def test_run_with_embedded_router_prints_its_endpoint(tmp_path):
    args = ["scenarios/grasp_form_rectangle.yaml", "--out", str(tmp_path / "r"), "--no-rerun"]
    done = cosim("run", *args, "--zenoh", "embedded", *[f"--set={s}" for s in SMALL])
    assert done.returncode == 0, done.stderr
    assert "embedded router listening on tcp/127.0.0.1:" in done.stderr
    assert json.loads((tmp_path / "r" / "result.json").read_text())["status"] == "ok"


@pytest.mark.slow
def test_zenoh_commands_without_a_router_fail_clearly(tmp_path):
    nobody = f"tcp/127.0.0.1:{free_port()}"
    args = ["scenarios/grasp_form_rectangle.yaml", "--out", str(tmp_path / "r"), "--zenoh"]
    done = cosim("run", *args, nobody)
    assert done.returncode == 2
    assert "could not connect to a Zenoh router" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "r").exists() and not (tmp_path / "r.partial").exists()
    done = cosim("record", "--connect", nobody, "--out", str(tmp_path / "x.mcap"))
    assert done.returncode == 2 and "Traceback" not in done.stderr
    for args in (
        ["record", "bad key//x", "--out", str(tmp_path / "y.mcap")],
        ["record", "--out", str(tmp_path / "no" / "such" / "x.mcap")],
        ["view", "a//b", "--save", str(tmp_path / "v.rrd")],
        ["view", "--save", str(tmp_path / "v.rrd"), "--spawn"],
    ):
        done = cosim(*args, "--connect", nobody)
        assert done.returncode == 2, args
        assert "Traceback" not in done.stderr and "error:" in done.stderr, args


@pytest.mark.slow
def test_router_restart_while_a_run_publishes(tmp_path):
    """The run outlives its router: frames reach the restarted router, and the run, stopped
    with Ctrl-C once they do (its GA would go on for long), ends cleanly with a complete
    local MCAP that holds every frame the new router got."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    serve = start("serve", "--listen", endpoint, "--runs-dir", str(tmp_path / "served"))
    wait_for_router(endpoint)
    run_dir = tmp_path / "run"
    run = start(
        "run",
        "scenarios/grasp_form_rectangle.yaml",
        "--out",
        str(run_dir),
        "--zenoh",
        endpoint,
        "--set=ga.generations=1500",
        "--set=verify.solutions=4",
    )
    partial = run_dir.with_name("run.partial")
    bag = tmp_path / "after.mcap"
    try:
        wait_for_file_text(run, "streaming to")
        # the run is publishing generations when the router dies
        assert wait_until(lambda: run_frames_in(partial / "recording.mcap") > 0, 120)
        stop(serve, signal.SIGKILL)
        serve = start("serve", "--listen", endpoint, "--runs-dir", str(tmp_path / "served"))
        wait_for_router(endpoint)
        rec = start("record", "--connect", endpoint, "--out", str(bag))
        wait_for_file_text(rec, "recording")
        # publishing resumed: the recorder writes a frame when the next one arrives, and the
        # GA publishes one per generation
        assert wait_until(lambda: run_frames_in(bag) > 0 or run.poll() is not None, 180)
        _, run_err = stop(run)  # Ctrl-C: the run stops at its next safe point
        stop(rec)
    finally:
        for p in (run, serve):
            if p.poll() is None:
                p.kill()
                p.communicate()
    assert "Traceback" not in run_err, run_err
    if run.returncode == 0:  # the GA had ended before the signal: the run completed
        folder, status = run_dir, "ok"
    else:
        assert run.returncode == 130, run_err
        folder, status = partial, "interrupted"
    assert is_complete(folder / "recording.mcap")
    assert json.loads((folder / "result.json").read_text())["status"] == status
    after = [f for f in read_frames(bag) if f.topic != SENTINEL]
    assert after, "publishing did not resume after the router restarted"
    own = {
        (f.topic, f.log_time_ns, json.dumps(f.data, sort_keys=True))
        for f in read_frames(folder / "recording.mcap")
    }
    assert all((f.topic, f.log_time_ns, json.dumps(f.data, sort_keys=True)) in own for f in after)


@pytest.mark.slow
def test_a_sweep_publishes_each_finished_point(server, tmp_path):
    """`cosim sweep --zenoh`: every point, failed ones too, arrives on
    cosim/<sweep_id>/sweep/point as the row the table holds."""
    import pandas as pd

    got: list[tuple[str, Frame]] = []
    listener = open_client(server)
    try:
        sub = listener.session.declare_subscriber(
            "cosim/*/sweep/point",
            lambda sample: got.append(f) if (f := frame_from_sample(sample)) else None,
        )
        probe = open_client(server)
        try:
            assert wait_routed(probe.session, "cosim/probe/sweep/point", 60)
        finally:
            probe.close()
        quick = ["ga.population=8", "ga.generations=3", "refine.solutions=0", "verify.solutions=0"]
        sets = [arg for item in quick for arg in ("--set", item)]
        grasp = str(ROOT / "scenarios" / "grasp_form_rectangle.yaml")
        out = tmp_path / "s"
        done = cosim(
            *("sweep", grasp, "--grid", "boundary_points=24,oops,32", *sets),
            *("--out", str(out), "--no-mcap", "--no-plots", "--zenoh", server),
            timeout=300,
        )
        assert done.returncode == 0, done.stderr
        assert wait_until(lambda: len(got) == 3, 60), got
        sub.undeclare()
    finally:
        listener.close()
    table = pd.read_parquet(out / "sweep.parquet")
    sweep_ids = {run_id for run_id, _ in got}
    assert len(sweep_ids) == 1 and f"zenoh: points on cosim/{sweep_ids.pop()}/" in done.stderr
    rows = sorted((frame.data for _, frame in got), key=lambda r: r["point"])
    assert [r["status"] for r in rows] == list(table["status"]) == ["ok", "invalid", "ok"]
    assert all(frame.topic == "/sweep/point" for _, frame in got)
    for row, (_, want) in zip(rows, table.iterrows(), strict=True):
        assert row["folder"] == want["folder"]
        if row["status"] == "ok":
            # the table names the objective with its unit; the published row by name (SI)
            assert row["best.moment_sum"] == pytest.approx(want["best.moment_sum [m]"])
