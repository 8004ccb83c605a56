"""`cosim submit`, `cosim status`, `cosim cancel`: the run server's control queries from the
command line, against a real server (router and worker processes) on loopback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bridge.zenoh_ctl import wait_for_run
from bridge.zenoh_session import open_client, open_router
from tools.serve import Server

ROOT = Path(__file__).resolve().parents[2]


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tools.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=180,
    )


def scenario(tmp_path: Path, generations: int, name: str = "grasp_form_rectangle") -> Path:
    text = (ROOT / "scenarios/grasp_form_rectangle.yaml").read_text()
    text = text.replace("population: 100", "population: 20")
    text = text.replace("generations: 200", f"generations: {generations}")
    text = text.replace("solutions: 4", "solutions: 1")
    path = tmp_path / f"{name}-{generations}.yaml"
    path.write_text(text)
    return path


@pytest.fixture
def server(tmp_path: Path):
    opened = open_router()
    srv = Server(opened, runs_dir=tmp_path / "runs", rerun=False, plots=False, max_runs=2)
    client = open_client(opened.endpoint)
    yield opened.endpoint, client.session, tmp_path / "runs"
    client.close()
    srv.close()


@pytest.mark.slow
def test_submit_wait_status_and_cancel_from_the_command_line(server, tmp_path: Path) -> None:
    endpoint, session, runs = server
    # --set reaches the server: the file asks for 5000 generations, the run does 5
    five = ["--set", "ga.generations=5"]
    done = cosim("submit", str(scenario(tmp_path, 5000)), "--connect", endpoint, "--wait", *five)
    assert done.returncode == 0, done.stderr
    run_id = done.stdout.splitlines()[0].strip()
    assert run_id.startswith("grasp_form_rectangle-")
    assert f"{run_id}: running" in done.stderr and "ga 5/5" in done.stderr
    assert f"run {run_id} ok" in done.stdout
    assert json.loads((runs / run_id / "result.json").read_text())["status"] == "ok"

    # a long run, cancelled from the command line while it runs
    started = cosim("submit", str(scenario(tmp_path, 5000)), "--connect", endpoint)
    assert started.returncode == 0, started.stderr
    long_id = started.stdout.strip()
    listed = cosim("status", "--connect", endpoint)
    assert listed.returncode == 0, listed.stderr
    assert run_id in listed.stdout and long_id in listed.stdout and " ok " in listed.stdout
    one = cosim("status", run_id, "--connect", endpoint)
    assert one.returncode == 0 and "state" in one.stdout and "ok" in one.stdout, one.stdout
    stopped = cosim("cancel", long_id, "--connect", endpoint)
    assert stopped.returncode == 0, stopped.stderr
    assert stopped.stdout.strip() in (f"{long_id}: cancelling", f"{long_id}: cancelled")
    assert wait_for_run(session, long_id, timeout_s=60)["state"] == "cancelled"
    # the worker stopped at a safe point: recordings closed, the folder says why
    partial = runs / f"{long_id}.partial"
    if (partial / "result.json").is_file():  # absent if cancelled before the run began
        assert json.loads((partial / "result.json").read_text())["status"] == "interrupted"


@pytest.mark.slow
def test_control_errors_are_one_line_and_exit_2(server, tmp_path: Path) -> None:
    endpoint, _, _ = server
    unknown = cosim("status", "no-such-run", "--connect", endpoint)
    assert unknown.returncode == 2 and unknown.stderr.startswith("error: no run 'no-such-run'")
    unknown = cosim("cancel", "no-such-run", "--connect", endpoint)
    assert unknown.returncode == 2 and "no run 'no-such-run'" in unknown.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(scenario(tmp_path, 5).read_text().replace("seed: 1", "seed: -1"))
    refused = cosim("submit", str(bad), "--connect", endpoint)
    assert refused.returncode == 2 and refused.stderr.startswith(f"{bad}:"), refused.stderr
    assert "Traceback" not in refused.stderr
