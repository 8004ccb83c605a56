"""`cosim sweep`: points, the table, failures as rows, resuming, and the same table on Dask."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tools import sweep as sw

ROOT = Path(__file__).resolve().parents[2]
GRASP = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
#: a grasp point in about a second: tiny GA, no refinement, no Exudyn
QUICK = ["ga.population=8", "ga.generations=3", "refine.solutions=0", "verify.solutions=0"]


def test_grid_and_random_points():
    assert sw.grid_points([sw.parse_grid("a=1,2"), sw.parse_grid("b.c=x,0.5")]) == [
        {"a": 1, "b.c": "x"},
        {"a": 1, "b.c": 0.5},
        {"a": 2, "b.c": "x"},
        {"a": 2, "b.c": 0.5},
    ]
    one = sw.random_points(5, [sw.parse_range("a=0:1"), sw.parse_range("b=-2:-1")], seed=3)
    assert one == sw.random_points(5, [("a", 0.0, 1.0), ("b", -2.0, -1.0)], seed=3)
    assert all(0 <= p["a"] <= 1 and -2 <= p["b"] <= -1 for p in one)
    for bad in ("a", "a=", "=1"):
        with pytest.raises(sw.SweepError):
            sw.parse_grid(bad)
    for bad in ("a=1", "a=2:1", "a=x:1"):
        with pytest.raises(sw.SweepError):
            sw.parse_range(bad)


def _plan(tmp: Path, points, **kw):
    return sw.plan_sweep(GRASP, points, overrides=QUICK, out=tmp, mcap=False, plots=False, **kw)


@pytest.mark.slow
def test_a_failing_point_is_a_row_and_a_resumed_sweep_skips_the_done_ones(tmp_path):
    points = sw.grid_points([sw.parse_grid("boundary_points=24,oops,32")])
    plan = _plan(tmp_path / "s", points)
    rows = sw.run_sweep(plan)
    assert [r["status"] for r in rows] == ["ok", "invalid", "ok"]
    assert "boundary_points" in rows[1]["error"]
    df = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    assert list(df["status"]) == ["ok", "invalid", "ok"]
    assert {"best.moment_sum [m]", "best.angle_sum [rad]", "time.wall_s"} <= set(df.columns)
    csv = pd.read_csv(tmp_path / "s" / "sweep.csv")
    assert list(csv["point"]) == [0, 1, 2]
    assert (tmp_path / "s" / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    # each point a normal run folder
    result = json.loads((tmp_path / "s" / "p0000" / "result.json").read_text())
    assert result["status"] == "ok" and result["solutions"]

    # an interrupted point (its folder left .partial) and the completed ones, started again
    done_mtime = (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns
    (tmp_path / "s" / "p0002").rename(tmp_path / "s" / "p0002.partial")
    again = _plan(tmp_path / "s", points)
    assert sorted(again.done) == [0] and [j.index for j in again.todo] == [1, 2]
    seen = []
    rows2 = sw.run_sweep(again, on_row=lambda row, done, total: seen.append(row["point"]))
    assert (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns == done_mtime
    assert not (tmp_path / "s" / "p0002.partial").exists()
    assert sorted(seen) == [0, 1, 2]
    assert sw.without_timing(sw.table(rows2)).equals(sw.without_timing(sw.table(rows)))


def test_a_folder_holding_another_sweep_is_refused(tmp_path):
    _plan(tmp_path / "s", [{"boundary_points": 24}])
    with pytest.raises(sw.SweepError, match="holds another sweep"):
        _plan(tmp_path / "s", [{"boundary_points": 32}])


@pytest.mark.slow
def test_dask_gives_the_local_table(tmp_path):
    from dask.distributed import LocalCluster

    points = sw.grid_points([sw.parse_grid("boundary_points=24,32"), sw.parse_grid("seed=1,2")])
    local = sw.run_sweep(_plan(tmp_path / "local", points), workers=2)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = sw.run_sweep(_plan(tmp_path / "dask", points), dask=cluster.scheduler_address)
    a, b = sw.without_timing(sw.table(local)), sw.without_timing(sw.table(remote))
    assert list(a["status"]) == ["ok"] * 4
    pd.testing.assert_frame_equal(a, b)
    # the Dask points ran on the cluster's workers, not here
    assert {r["worker"] for r in remote}.isdisjoint({r["worker"] for r in local})


@pytest.mark.slow
def test_the_cli_sweeps_and_reports_bad_arguments(tmp_path):
    base = [sys.executable, "-m", "tools.cli", "sweep", str(GRASP)]
    quick = [a for q in QUICK for a in ("--set", q)] + ["--no-mcap", "--no-plots"]
    bad = subprocess.run(
        [*base, "--grid", "seed=1", "--random", "3"], capture_output=True, text=True, cwd=ROOT
    )
    assert bad.returncode == 2 and "--grid" in bad.stderr
    bad = subprocess.run(
        [*base, "--random", "2", "--range", "seed=3:1"], capture_output=True, text=True, cwd=ROOT
    )
    assert bad.returncode == 2 and "lo < hi" in bad.stderr
    args = ["--random", "2", "--range", "object.width=0.15:0.25", "--out", str(tmp_path / "r")]
    run = subprocess.run(
        [*base, *args, *quick],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "2 of 2 points ok" in run.stdout
    df = pd.read_parquet(tmp_path / "r" / "sweep.parquet")
    assert df["object.width"].between(0.15, 0.25).all()
