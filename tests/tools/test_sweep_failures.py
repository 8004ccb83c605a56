"""`cosim sweep` when processes die, with real processes: a point that kills its worker
(os._exit), a pool worker or a Dask worker SIGKILLed while it runs a point, the sweep's own
client SIGKILLed and the same command run again. Points are the probe kind's (no GA); a
point with a `gate` waits for that file, so a test acts while the point is surely running."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
from contextlib import contextmanager
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import wait_until
from tests.fixtures.sweep_probe import site
from tools import sweep as sw

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
PROBE = site.HERE / "probe.yaml"
TIMEOUT_S = 240.0


def _pid(gate: Path) -> int | None:
    """The pid of the process that waits for `gate` (None until it has written it)."""
    try:
        return int(Path(f"{gate}.pid").read_text())
    except (OSError, ValueError):
        return None


def _check_rows(sweep_dir: Path, rows: list[dict], points: list[dict], scale: float) -> None:
    """Each row: its point's parameters, ok, its best values the hand-worked ones (scale x
    (3, 0.5), see the probe kind) and those of its own result.json, read here."""
    assert [r["point"] for r in rows] == list(range(len(points)))
    for row, params in zip(rows, points, strict=True):
        assert {k: row[k] for k in params} == params
        assert row["status"] == "ok", row
        assert (row["best.up"], row["best.down"]) == (3.0 * scale, 0.5 * scale)
        result = json.loads((sweep_dir / row["folder"] / "result.json").read_text())
        feasible = [s["objectives"] for s in result["solutions"] if s["feasible"]]
        assert row["best.up"] == max(o["up"] for o in feasible)
        assert row["best.down"] == min(o["down"] for o in feasible)


def _folders(sweep_dir: Path) -> list[str]:
    return sorted(p.name for p in sweep_dir.iterdir() if p.is_dir())


def test_a_point_that_kills_its_pool_worker_fails_alone(probe_env, tmp_path):
    """os._exit in a pool worker: that point a failed row, the others ok, then resumable."""
    points = [{"scale": s} for s in (1, 2, 3, 4, 5)]
    points[2] = {"scale": 3, "crash": "exit"}
    plan = sw.plan_sweep(PROBE, points, out=tmp_path / "s", mcap=False, plots=False)
    rows = sw.run_sweep(plan, workers=2)
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "ok", "ok"]
    assert rows[2]["error"].startswith("worker: BrokenProcessPool")
    assert [r["best.up"] for r in rows if r["status"] == "ok"] == [3.0, 6.0, 12.0, 15.0]
    assert len({r["worker"] for r in rows if r["status"] == "ok"}) >= 2  # several processes
    assert _folders(tmp_path / "s") == ["p0000", "p0001", "p0002.partial", "p0003", "p0004"]
    assert not (tmp_path / "s" / "p0002.partial" / sw.ROW_FILE).exists()
    df = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    assert list(df["status"]) == ["ok", "ok", "failed", "ok", "ok"]
    again = sw.plan_sweep(PROBE, points, out=tmp_path / "s", mcap=False, plots=False)
    assert sorted(again.done) == [0, 1, 3, 4] and [j.index for j in again.todo] == [2]


def test_a_pool_worker_sigkilled_mid_point_has_its_point_run_again(probe_env, tmp_path):
    """SIGKILL to the pool worker running a point: that point runs again; every point ok."""
    gate = tmp_path / "gate"
    points = [{"scale": 2, "gate": None}, {"scale": 2, "gate": str(gate)}]
    points += [{"scale": 2, "gate": None}, {"scale": 2, "gate": None}]
    plan = sw.plan_sweep(PROBE, points, out=tmp_path / "s", mcap=False, plots=False)
    seen: list[int] = []
    out: dict = {}

    def sweep() -> None:
        try:
            out["rows"] = sw.run_sweep(
                plan, workers=2, on_row=lambda row, done, total: seen.append(row["point"])
            )
        except BaseException as exc:  # shown by the assertion below
            out["error"] = exc

    thread = threading.Thread(target=sweep, daemon=True)
    thread.start()
    assert wait_until(lambda: _pid(gate) is not None, TIMEOUT_S)
    first = _pid(gate)
    assert first != os.getpid()
    os.kill(first, signal.SIGKILL)
    assert wait_until(lambda: _pid(gate) not in (None, first) or not thread.is_alive(), TIMEOUT_S)
    gate.touch()
    thread.join(TIMEOUT_S)
    assert not thread.is_alive() and "error" not in out, out.get("error")
    _check_rows(tmp_path / "s", out["rows"], points, scale=2.0)
    assert sorted(seen) == [0, 1, 2, 3]
    assert _folders(tmp_path / "s") == ["p0000", "p0001", "p0002", "p0003"]
    assert out["rows"][1]["worker"].endswith(f":{_pid(gate)}")


def test_a_killed_sweep_client_resumes_with_the_same_command(probe_env, tmp_path):
    """SIGKILL to `cosim sweep` mid-sweep; the same command again skips the done points."""
    gates = [tmp_path / f"g{i}" for i in range(3)]
    cmd = [sys.executable, "-m", "tools.cli", "sweep", str(PROBE)]
    cmd += ["--grid", "gate=" + ",".join(str(g) for g in gates), "--set", "scale=2"]
    cmd += ["--out", str(tmp_path / "s"), "--no-mcap", "--no-plots"]
    gates[0].touch()
    with (tmp_path / "first.log").open("w") as log:
        first = subprocess.Popen(cmd, cwd=ROOT, env=probe_env, stdout=log, stderr=log)
        try:
            done = tmp_path / "s" / "p0000" / sw.ROW_FILE
            assert wait_until(lambda: done.is_file() and _pid(gates[1]) is not None, TIMEOUT_S)
            assert _pid(gates[1]) == first.pid  # the client runs the points (one worker)
            first.send_signal(signal.SIGKILL)
            assert first.wait(TIMEOUT_S) == -signal.SIGKILL
        finally:
            if first.poll() is None:
                first.kill()
    assert _folders(tmp_path / "s") == ["p0000", "p0001.partial"]
    mtime = (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns
    for g in gates[1:]:
        g.touch()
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


# -- a real Dask cluster: a scheduler and workers as processes of their own -----------------
@contextmanager
def _dask_processes(tmp: Path, env: dict[str, str]):
    """`start(*args)` runs `python -m dask ARGS --no-dashboard` logging to tmp/dask.log; every
    process started is stopped at the end (terminated, killed if it lingers)."""
    procs: list[subprocess.Popen] = []
    logs = (tmp / "dask.log").open("w")

    def start(*args: str) -> subprocess.Popen:
        cmd = [sys.executable, "-m", "dask", *args, "--no-dashboard"]
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=logs, stderr=logs)
        procs.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in reversed(procs):
            if proc.poll() is None:
                proc.terminate()
        for proc in procs:
            try:
                proc.wait(60)
            except subprocess.TimeoutExpired:
                proc.kill()
        logs.close()


@contextmanager
def _cluster(tmp: Path, env: dict[str, str], **config: str):
    """`dask scheduler` on a free loopback port (its address from --scheduler-file), and a
    way to start `dask worker`s on it (each 1 process, 1 thread); all stopped at the end."""
    env = dict(env) | {f"DASK_DISTRIBUTED__SCHEDULER__{k.upper()}": v for k, v in config.items()}
    file = tmp / "scheduler.json"

    def address() -> str | None:
        try:
            return json.loads(file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            return None

    with _dask_processes(tmp, env) as start:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(file))
        assert wait_until(lambda: address() is not None, TIMEOUT_S)
        addr = address()
        assert addr is not None and addr.startswith("tcp://127.0.0.1:")

        def worker(*extra: str) -> subprocess.Popen:
            return start("worker", addr, "--nworkers", "1", "--nthreads", "1", *extra)

        yield addr, worker


def _wait_for_workers(address: str, n: int) -> None:
    from dask.distributed import Client

    with Client(address, timeout=TIMEOUT_S) as client:
        client.wait_for_workers(n, timeout=TIMEOUT_S)


def test_dask_worker_sigkilled_mid_sweep_and_a_fresh_one_joining(probe_env, tmp_path):
    """A Dask worker SIGKILLed while it runs a point, another joining: every point ends
    once and ok, one folder each, and the table equals the local pool's but for timing."""
    gates = [tmp_path / f"g{i}" for i in range(4)]
    points = [{"gate": str(g)} for g in gates]
    with _cluster(tmp_path, probe_env) as (address, worker):
        first = worker("--no-nanny")
        _wait_for_workers(address, 1)
        plan = sw.plan_sweep(
            PROBE, points, overrides=["scale=2"], out=tmp_path / "dask", mcap=False, plots=False
        )
        seen: list[int] = []
        out: dict = {}

        def sweep() -> None:
            try:
                out["rows"] = sw.run_sweep(
                    plan, dask=address, on_row=lambda row, done, total: seen.append(row["point"])
                )
            except BaseException as exc:  # shown by the assertion below
                out["error"] = exc

        thread = threading.Thread(target=sweep, daemon=True)
        thread.start()
        assert wait_until(lambda: any(_pid(g) == first.pid for g in gates), TIMEOUT_S)
        running = next(g for g in gates if _pid(g) == first.pid)
        assert Path(plan.jobs[gates.index(running)].run_dir + ".partial").is_dir()
        first.send_signal(signal.SIGKILL)
        assert first.wait(TIMEOUT_S) == -signal.SIGKILL
        fresh = worker("--no-nanny")
        _wait_for_workers(address, 1)
        for g in gates:
            g.touch()
        thread.join(TIMEOUT_S)
        assert not thread.is_alive() and "error" not in out, out.get("error")
    rows = out["rows"]
    _check_rows(tmp_path / "dask", rows, points, scale=2.0)
    assert sorted(seen) == [0, 1, 2, 3]  # each point ended once
    assert {r["worker"].rsplit(":", 1)[1] for r in rows} == {str(fresh.pid)}
    assert _folders(tmp_path / "dask") == ["p0000", "p0001", "p0002", "p0003"]
    # the same points in the local pool: the same table but for where and how fast
    local = sw.plan_sweep(
        PROBE, points, overrides=["scale=2"], out=tmp_path / "local", mcap=False, plots=False
    )
    local_rows = sw.run_sweep(local, workers=2)
    _check_rows(tmp_path / "local", local_rows, points, scale=2.0)
    a = sw.without_timing(pd.read_parquet(tmp_path / "dask" / "sweep.parquet"))
    b = sw.without_timing(pd.read_parquet(tmp_path / "local" / "sweep.parquet"))
    assert "result_hash" in a and "best.up" in a and not any(c.startswith("time.") for c in a)
    pd.testing.assert_frame_equal(a, b)


def test_a_point_that_kills_dask_workers_is_a_failed_row(probe_env, tmp_path):
    """os._exit on a Dask worker (restarted by its nanny): KilledWorker, a failed row; the
    sweep goes on and the other points are ok."""
    points = [{"scale": 1}, {"scale": 2, "crash": "exit"}, {"scale": 3}]
    # one task at a time on the worker, and a task that killed one worker is not retried
    with _cluster(tmp_path, probe_env, allowed_failures="0", worker_saturation="1.0") as (
        address,
        worker,
    ):
        worker()
        _wait_for_workers(address, 1)
        plan = sw.plan_sweep(PROBE, points, out=tmp_path / "s", mcap=False, plots=False)
        rows = sw.run_sweep(plan, dask=address)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "KilledWorker" in rows[1]["error"] and rows[1]["error"].startswith("worker: ")
    assert (rows[0]["best.up"], rows[2]["best.up"]) == (3.0, 9.0)
    assert (rows[0]["best.down"], rows[2]["best.down"]) == (0.5, 1.5)
    assert _folders(tmp_path / "s") == ["p0000", "p0001.partial", "p0002"]
