"""`cosim sweep` when a point's run raises in its worker (its row file unreadable, so
`run_point` itself fails): a failed row naming the error, locally and on Dask, the other
points ok. The probe kind's points; the pool forked, the Dask cluster in this process."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import pytest

from tests.fixtures.sweep_probe import site
from tools import sweep as sw

PROBE = site.HERE / "probe.yaml"


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    for module in ("tools.runner", "tools.sweep_plot"):  # imported once, outside the tests
        importlib.import_module(module)
    added = site.enable(tmp_path_factory.mktemp("probe-site"))
    yield PROBE
    site.disable(added)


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
