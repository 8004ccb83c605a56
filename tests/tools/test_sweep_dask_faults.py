"""`cosim sweep --dask` when the client or the scheduler dies, on a real cluster: `dask
scheduler` and `dask worker` as processes on loopback, the sweep folder on this file
system, `cosim sweep` as its own process. Points are the probe kind's; a point with a
`gate` waits for that file, so a test acts while the point is surely running (see
test_sweep_failures.py for dying workers and the local pool)."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import wait_until
from tests.tools.test_sweep_failures import (
    PROBE,
    ROOT,
    TIMEOUT_S,
    _check_rows,
    _cluster,
    _dask_processes,
    _folders,
    _pid,
    _wait_for_workers,
)
from tools import sweep as sw


def _command(tmp: Path, gates: list[Path], address: str) -> list[str]:
    cmd = [sys.executable, "-m", "tools.cli", "sweep", str(PROBE)]
    cmd += ["--grid", "gate=" + ",".join(str(g) for g in gates), "--set", "scale=2"]
    return [*cmd, "--out", str(tmp / "s"), "--no-mcap", "--no-plots", "--dask", address]


def _text(path: Path) -> str:
    try:
        return path.read_text()
    except OSError:
        return ""


def _processing(address: str) -> int:
    """How many tasks the scheduler has given its workers."""
    from dask.distributed import Client

    with Client(address, timeout=TIMEOUT_S) as client:
        return sum(len(keys) for keys in client.processing().values())


def _worker_pid(row: dict) -> int:
    return int(row["worker"].rsplit(":", 1)[1])


@pytest.mark.slow
def test_a_killed_dask_sweep_client_resumes_with_the_same_command(probe_env, tmp_path):
    """SIGKILL to `cosim sweep --dask` while a worker runs a point; the same command again:
    the done point is not redone, the half-written one is not counted as done, the point
    the dead client's worker was running is not run a second time beside it, the rest run:
    every point once in the table and ok, one folder each."""
    gates = [tmp_path / f"g{i}" for i in range(4)]
    cmd = _command(tmp_path, gates, "ADDRESS")
    gates[0].touch()
    with _cluster(tmp_path, probe_env) as (address, worker):
        cmd[-1] = address
        workers = [worker("--no-nanny"), worker("--no-nanny")]
        _wait_for_workers(address, 2)
        pids = {w.pid for w in workers}
        first_log, again_log = tmp_path / "first.log", tmp_path / "again.log"
        with first_log.open("w") as log:
            first = subprocess.Popen(cmd, cwd=ROOT, env=probe_env, stdout=log, stderr=log)
            try:
                done = tmp_path / "s" / "p0000" / sw.ROW_FILE
                running = lambda: [g for g in gates[1:] if _pid(g) in pids]  # noqa: E731
                assert wait_until(lambda: done.is_file() and len(running()) == 2, TIMEOUT_S)
                first.send_signal(signal.SIGKILL)
                assert first.wait(TIMEOUT_S) == -signal.SIGKILL
            finally:
                if first.poll() is None:
                    first.kill()
        orphans = {str(g): _pid(g) for g in running()}  # still running on the workers
        assert (tmp_path / "s" / "p0000").is_dir() and not (tmp_path / "s" / "p0001").exists()
        mtime = (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns
        fresh = worker("--no-nanny")  # a free worker: nothing stops it running a point twice
        _wait_for_workers(address, 3)
        with again_log.open("w") as log:
            again = subprocess.Popen(cmd, cwd=ROOT, env=probe_env, stdout=log, stderr=log)
            try:
                plan_line = r"4 points,\s+(\d+) done\s+already"
                assert wait_until(lambda: re.search(plan_line, _text(again_log)), TIMEOUT_S)
                assert re.search(plan_line, _text(again_log))[1] == "1", _text(again_log)
                # the new points reach the workers (one on each), then every gate opens
                assert wait_until(lambda: _processing(address) >= 3, TIMEOUT_S)
                for g in gates:
                    g.touch()
                assert again.wait(TIMEOUT_S) == 0, _text(again_log)
            finally:
                if again.poll() is None:
                    again.kill()
    assert "4 of 4 points ok" in _text(again_log), _text(again_log)
    assert (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns == mtime
    assert _folders(tmp_path / "s") == ["p0000", "p0001", "p0002", "p0003"]
    rows = pd.read_parquet(tmp_path / "s" / "sweep.parquet").to_dict("records")
    _check_rows(tmp_path / "s", rows, [{"gate": str(g)} for g in gates], scale=2.0)
    # the points the dead client left running are the rows of those runs, not of new ones
    by_gate = {r["gate"]: _worker_pid(r) for r in rows}
    assert {g: by_gate[g] for g in orphans} == orphans
    assert fresh.pid not in {by_gate[g] for g in orphans}


def test_a_point_is_run_by_one_process_at_a_time(probe, tmp_path):
    """Two runs of one point at once (a killed client's worker still on it, a new client's
    worker given it again): the second waits and gives the first's row, one folder."""
    gate = tmp_path / "gate"
    plan = sw.plan_sweep(probe, [{"gate": str(gate)}], out=tmp_path / "s", mcap=False, plots=False)
    job = plan.jobs[0]
    rows: dict[str, dict] = {}
    first = threading.Thread(target=lambda: rows.update(first=sw.run_point(job)), daemon=True)
    first.start()
    assert wait_until(lambda: _pid(gate) is not None, TIMEOUT_S)
    second = threading.Thread(target=lambda: rows.update(second=sw.run_point(job)), daemon=True)
    second.start()
    second.join(0.5)  # it is waiting for the lock, or (a bug) running the point again
    gate.touch()
    first.join(TIMEOUT_S)
    second.join(TIMEOUT_S)
    assert not first.is_alive() and not second.is_alive()
    assert rows["first"]["status"] == "ok", rows["first"]
    assert rows["second"] == rows["first"]  # the stored row, its timing too
    assert _folders(tmp_path / "s") == ["p0000"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def _restartable(tmp: Path, env: dict[str, str]):
    """A scheduler on a fixed loopback port that a test can SIGKILL and start again there,
    and `dask worker`s on it; all stopped at the end."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    with _dask_processes(tmp, env) as start:

        def scheduler() -> subprocess.Popen:
            return start("scheduler", "--host", "127.0.0.1", "--port", str(port))

        def worker() -> subprocess.Popen:
            return start("worker", address, "--nworkers", "1", "--nthreads", "1")

        yield address, scheduler, worker


@pytest.mark.slow
def test_a_restarted_scheduler_stops_the_sweep_saying_what_to_do(probe_env, tmp_path):
    """SIGKILL to the scheduler mid-sweep and a new one on its address: the sweep exits 1
    with one line saying to run the same command again (its workers stopped with the
    scheduler, its points were cancelled: Dask does not carry them over); the finished
    point is in the table and kept; the same command on the new cluster runs the rest."""
    gates = [tmp_path / f"g{i}" for i in range(3)]
    gates[0].touch()
    log_file = tmp_path / "first.log"
    with _restartable(tmp_path, probe_env) as (address, scheduler, worker):
        old = scheduler()
        old_worker = worker()
        _wait_for_workers(address, 1)
        cmd = _command(tmp_path, gates, address)
        with log_file.open("w") as log:
            first = subprocess.Popen(cmd, cwd=ROOT, env=probe_env, stdout=log, stderr=log)
            try:
                done = tmp_path / "s" / "p0000" / sw.ROW_FILE
                assert wait_until(lambda: done.is_file() and _pid(gates[1]), TIMEOUT_S)
                old.send_signal(signal.SIGKILL)
                assert old.wait(TIMEOUT_S) == -signal.SIGKILL
                scheduler()
                assert first.wait(TIMEOUT_S) == 1, _text(log_file)
            finally:
                if first.poll() is None:
                    first.kill()
        text = _text(log_file)
        lines = [line for line in text.splitlines() if line.startswith("error:")]
        assert len(lines) == 1, text
        assert f"lost the Dask scheduler at {address}" in lines[0]
        assert "2 point(s) not finished" in lines[0] and "run the same command" in lines[0]
        assert "Traceback" not in text, text
        table = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
        assert list(table["point"]) == [0] and list(table["status"]) == ["ok"]
        mtime = (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns
        assert old_worker.wait(TIMEOUT_S) is not None  # it stops with its scheduler
        for g in gates:
            g.touch()
        worker()
        _wait_for_workers(address, 1)
        again = subprocess.run(
            cmd, cwd=ROOT, env=probe_env, capture_output=True, text=True, timeout=TIMEOUT_S
        )
    assert again.returncode == 0, again.stderr
    assert re.search(r"3 points,\s+1 done\s+already", again.stderr), again.stderr
    assert "3 of 3 points ok" in again.stdout
    assert (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns == mtime
    assert _folders(tmp_path / "s") == ["p0000", "p0001", "p0002"]
    rows = pd.read_parquet(tmp_path / "s" / "sweep.parquet").to_dict("records")
    _check_rows(tmp_path / "s", rows, [{"gate": str(g)} for g in gates], scale=2.0)
