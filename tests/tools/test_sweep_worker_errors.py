"""`cosim sweep`'s workers: a point whose run raises in its worker (its row file unreadable,
so `run_point` itself fails) is a failed row naming the error, locally and on Dask; a pool of
N runs N points at once; an interrupted pool sweep starts no more points. The probe kind's
points; the pool forked, the Dask cluster in this process."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest

from tests.conftest import wait_until
from tests.fixtures.sweep_probe import site
from tools import sweep as sw

PROBE = site.PROBE


def _plan_with_a_broken_row(out):
    """Three points; point 1's folder holds a row file that is not JSON (written after the
    plan read the folder, as a half-written file from elsewhere would be)."""
    plan = sw.plan_sweep(PROBE, [{"scale": s} for s in (1, 2, 3)], out=out, mcap=False)
    broken = Path(plan.jobs[1].run_dir)
    broken.mkdir()
    (broken / sw.ROW_FILE).write_text("{not json")
    return plan


def _check(rows) -> None:
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert rows[1]["error"].startswith("worker: JSONDecodeError: ")
    assert (rows[1]["point"], rows[1]["folder"], rows[1]["scale"]) == (1, "p0001", 2)
    assert (rows[0]["best.up"], rows[2]["best.up"]) == (3.0, 9.0)


def test_a_point_raising_in_a_pool_worker_is_a_failed_row(probe, tmp_path, monkeypatch):
    """Local pool: the error comes back through the future, as a failed row of that point."""
    monkeypatch.setattr(sw, "POOL_START", "fork")
    plan = _plan_with_a_broken_row(tmp_path / "s")
    _check(sw.run_sweep(plan, workers=2))


def test_a_point_raising_on_dask_is_a_failed_row(probe, tmp_path):
    """Dask: the task's exception comes back through the future, a failed row of that point."""
    from dask.distributed import LocalCluster

    plan = _plan_with_a_broken_row(tmp_path / "s")
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    ) as cluster:
        rows = sw.run_sweep(plan, dask=cluster.scheduler_address)
    _check(rows)
    assert json.loads((tmp_path / "s" / "p0002" / sw.ROW_FILE).read_text()) == rows[2]


def _pid(gate: Path) -> int | None:
    try:
        return int(Path(f"{gate}.pid").read_text())
    except (OSError, ValueError):
        return None


def test_a_pool_of_three_runs_three_points_at_once(probe, tmp_path, monkeypatch):
    """workers=3: three gated points all wait at the same time, in three processes."""
    monkeypatch.setattr(sw, "POOL_START", "fork")
    gates = [tmp_path / f"g{i}" for i in range(3)]
    plan = sw.plan_sweep(
        PROBE, [{"gate": str(g)} for g in gates], out=tmp_path / "s", mcap=False, plots=False
    )
    out: dict = {}
    thread = threading.Thread(target=lambda: out.update(rows=sw.run_sweep(plan, workers=3)))
    thread.start()
    try:
        assert wait_until(lambda: all(_pid(g) is not None for g in gates), 120)
    finally:
        for g in gates:
            g.touch()
        thread.join(120)
    assert len({_pid(g) for g in gates}) == 3
    assert [r["status"] for r in out["rows"]] == ["ok"] * 3


def test_an_interrupted_pool_sweep_runs_no_more_points(probe, tmp_path, monkeypatch):
    """Ctrl-C at the first row: the points not yet started are cancelled, not run."""
    monkeypatch.setattr(sw, "POOL_START", "fork")
    gate = tmp_path / "gate"  # the other points wait for it: none ends before the first
    points = [{"gate": None}] + [{"gate": str(gate), "scale": s} for s in range(1, 12)]
    plan = sw.plan_sweep(PROBE, points, out=tmp_path / "s", mcap=False, plots=False)

    def stop(row, done, total):
        gate.touch()  # the points already running may end
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(plan, workers=2, on_row=stop)
    finished = [p for p in (tmp_path / "s").iterdir() if (p / sw.ROW_FILE).is_file()]
    # the first, those running (2) and those handed to the pool already (2 + 1 more): not 12
    assert 1 <= len(finished) <= 6
