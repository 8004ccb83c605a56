"""`cosim sweep` against values worked out by hand: the probe kind's known best objectives
(one maximised, one minimised), each row against its own result.json, the points against
the grid and the ranges given, and resuming. Fast: the probe runs no GA (a warm start)."""

from __future__ import annotations

import datetime
import hashlib
import json
import os
import socket
import time
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sim.core.scenario import ScenarioError
from sim.kinds.grasp.problem import FORM_OBJECTIVES
from tests.fixtures.sweep_probe import site
from tools import sweep as sw

PROBE = site.PROBE
#: x = 0..4; up = scale x (max), down = scale ((x-1)^2 + 0.5) (min), feasible x <= limit
HAND = {  # (scale, limit) -> (best.up, best.down); see tests/fixtures/sweep_probe/kind.py
    (2.0, 3.5): (6.0, 1.0),  # feasible x 0..3: up 0,2,4,6; down 3,1,3,9 (x = 4: up 8)
    (0.5, 1.5): (0.5, 0.25),  # feasible x 0, 1: up 0, 0.5; down 0.75, 0.25
    (3.0, 0.0): (0.0, 4.5),  # only x = 0: up 0, down 4.5
}


def _plan(out: Path, points, overrides=(), **kw):
    kw = {"mcap": False, "plots": False} | kw
    return sw.plan_sweep(PROBE, points, overrides=list(overrides), out=out, **kw)


def _result(sweep_dir: Path, row: dict) -> dict:
    return json.loads((sweep_dir / row["folder"] / "result.json").read_text())


def test_best_is_the_max_of_a_maximised_and_the_min_of_a_minimised_objective():
    """_best on a hand-made grasp result.json: senses from the grasp problem, feasible only."""
    senses = {o.name: o.sense for o in FORM_OBJECTIVES}
    assert senses == {"moment_sum": "max", "angle_sum": "min"}
    sols = [
        {"objectives": {"moment_sum": 0.30, "angle_sum": 0.9}, "feasible": True},
        {"objectives": {"moment_sum": 0.55, "angle_sum": 1.7}, "feasible": True},
        {"objectives": {"moment_sum": 0.10, "angle_sum": 0.4}, "feasible": True},
        {"objectives": {"moment_sum": 9.00, "angle_sum": 0.01}, "feasible": False},
        {"objectives": {"moment_sum": 0.42}, "feasible": True},  # angle_sum missing
    ]
    best = sw._best({"solutions": sols}, senses)
    assert best == {"best.moment_sum": 0.55, "best.angle_sum": 0.4}
    none = sw._best({"solutions": [sols[3]]}, senses)
    assert none == {"best.moment_sum": None, "best.angle_sum": None}
    assert sw._best({}, senses) == {"best.moment_sum": None, "best.angle_sum": None}
    assert sw._best({"solutions": sols}, {}) == {}


def test_probe_rows_have_the_hand_worked_best_values_and_match_their_result_json(probe, tmp_path):
    """best.up/best.down equal the hand-worked numbers, and each row its own result.json."""
    grid = [sw.parse_grid("scale=2,0.5,3"), sw.parse_grid("limit=3.5,1.5,0")]
    points = sw.grid_points(grid)
    plan = _plan(tmp_path / "s", points)
    rows = [sw.run_point(job) for job in plan.jobs]  # run_sweep's own tests draw the picture
    sw.write_table(plan.sweep_dir, rows)
    assert [{k: r[k] for k in ("scale", "limit")} for r in rows] == [
        {"scale": s, "limit": lim} for s in (2, 0.5, 3) for lim in (3.5, 1.5, 0)
    ]
    assert [r["point"] for r in rows] == list(range(9))
    assert [r["folder"] for r in rows] == [f"p{i:04d}" for i in range(9)]
    for row in rows:
        assert row["status"] == "ok" and row["error"] is None
        assert not list((tmp_path / "s" / row["folder"]).glob("*.png"))  # plots=False
        key = (float(row["scale"]), float(row["limit"]))
        if key in HAND:
            assert (row["best.up"], row["best.down"]) == pytest.approx(HAND[key], abs=1e-12)
        result = _result(tmp_path / "s", row)
        feasible = [s["objectives"] for s in result["solutions"] if s["feasible"] is True]
        assert row["best.up"] == max(o["up"] for o in feasible)
        assert row["best.down"] == min(o["down"] for o in feasible)
        assert row["solutions"] == len(result["solutions"]) == 5
        assert row["feasible"] is True
        assert row["passed"] is None  # verify.solutions = 0: nothing simulated
        kept = {k: v for k, v in result.items() if k != "timing"}
        digest = hashlib.sha256(json.dumps(kept, sort_keys=True).encode()).hexdigest()[:16]
        assert row["result_hash"] == digest
        for k, v in result["timing"].items():
            assert row[f"time.{k}"] == pytest.approx(v) and type(row[f"time.{k}"]) is float
        assert row["time.wall_s"] >= row["time.ga_s"] > 0 and row["time.cpu_s"] > 0
        assert json.loads((tmp_path / "s" / row["folder"] / "sweep_row.json").read_text()) == row
    # the table on disk: the same numbers, the parameters as given
    df = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    assert list(df["scale"]) == [2, 2, 2, 0.5, 0.5, 0.5, 3, 3, 3]
    assert list(df["limit"]) == [3.5, 1.5, 0] * 3
    assert list(df.loc[[0, 4, 8], "best.up"]) == [6.0, 0.5, 0.0]
    assert list(df.loc[[0, 4, 8], "best.down"]) == [1.0, 0.25, 4.5]
    csv = pd.read_csv(tmp_path / "s" / "sweep.csv")
    assert list(csv["best.down"]) == pytest.approx(list(df["best.down"]))
    assert list(csv["folder"]) == [f"p{i:04d}" for i in range(9)]
    # differing results, differing digests; the same point run again, the same digest
    assert len(set(df["result_hash"])) == 9
    again = sw.run_sweep(_plan(tmp_path / "again", points[:1]))
    assert again[0]["result_hash"] == rows[0]["result_hash"]
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == sorted(
        [f"p{i:04d}" for i in range(9)]
        + ["sweep.json", "sweep.parquet", "sweep.csv"]
        + [f".p{i:04d}.lock" for i in range(9)]  # a point runs in one process at a time
    )


def test_no_feasible_solution_gives_no_best_and_verdicts_give_passed(probe, tmp_path):
    """limit < 0: nothing feasible (best None); simulated verdicts decide `passed`."""
    points = [
        {"limit": -1.0},
        {"verify.solutions": 2, "verdict": "pass"},
        {"verify.solutions": 2, "verdict": "fail"},
        {"verify.solutions": 2, "verdict": "none"},
        {"verify.solutions": 2, "verdict": "first"},
    ]
    rows = sw.run_sweep(_plan(tmp_path / "s", points))
    assert [r["status"] for r in rows] == ["ok"] * 5
    assert rows[0]["best.up"] is None and rows[0]["best.down"] is None
    assert rows[0]["feasible"] is False and rows[0]["solutions"] == 5
    assert [r["passed"] for r in rows] == [None, True, False, None, False]  # one fails: False
    assert [r["best.up"] for r in rows[1:]] == [3.0, 3.0, 3.0, 3.0]
    df = sw.table(rows)
    assert df["best.up"].isna().tolist() == [True, False, False, False, False]


def test_failed_and_invalid_points_are_rows_and_run_again_on_resume(probe, tmp_path):
    """A point that raises is 'failed', one the schema refuses 'invalid'; both re-run."""
    points = [{"scale": 2}, {"crash": "raise"}, {"scale": -1}, {"scale": 0.5, "limit": 1.5}]
    plan = _plan(tmp_path / "s", points)
    assert plan.sweep_id.startswith("sweep_probe-sweep-") and not plan.done
    rows = sw.run_sweep(plan)
    assert [r["status"] for r in rows] == ["ok", "failed", "invalid", "ok"]
    assert rows[1]["error"] == "RuntimeError: the probe was told to fail"
    assert "scale" in rows[2]["error"] and "greater than 0" in rows[2]["error"]
    for bad in rows[1:3]:
        assert "best.up" not in bad and bad["feasible"] is None
        assert "result_hash" not in bad and bad["solutions"] is None
        assert bad["time.wall_s"] > 0 and bad["worker"] == rows[0]["worker"]
    assert (rows[3]["best.up"], rows[3]["best.down"]) == (0.5, 0.25)
    names = {p.name for p in (tmp_path / "s").iterdir()}
    assert {"p0000", "p0001.partial", "p0003"} <= names
    assert not {"p0001", "p0002", "p0002.partial"} & names
    df = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    assert list(df["status"]) == ["ok", "failed", "invalid", "ok"]
    assert list(df["best.up"].fillna(-1)) == [6.0, -1, -1, 0.5]
    assert df["error"].isna().tolist() == [True, False, False, True]

    # again: the ok points are done (their folders untouched), the others run again
    mtime = (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns
    again = _plan(tmp_path / "s", points)
    assert again.sweep_id == plan.sweep_id
    assert sorted(again.done) == [0, 3] and [j.index for j in again.todo] == [1, 2]
    assert again.done[0] == rows[0]
    seen: list[tuple] = []
    published: list[int] = []
    rows2 = sw.run_sweep(
        again,
        on_row=lambda row, done, total: seen.append(
            (row["point"], row.get("skipped"), done, total)
        ),
        publish=lambda row: published.append(row["point"]),
    )
    assert seen[:2] == [(0, True, 2, 4), (3, True, 2, 4)]
    assert sorted(seen[2:]) == [(1, None, 3, 4), (2, None, 4, 4)]
    assert sorted(published) == [1, 2]
    assert (tmp_path / "s" / "p0000" / "result.json").stat().st_mtime_ns == mtime
    assert [r["status"] for r in rows2] == ["ok", "failed", "invalid", "ok"]
    assert not any("skipped" in r for r in rows2)
    assert "skipped" not in pd.read_parquet(tmp_path / "s" / "sweep.parquet").columns


def test_a_completed_folder_without_its_row_and_a_stale_partial_run_again(probe, tmp_path):
    """A run folder without sweep_row.json is not done: it is removed and the point re-run."""
    points = [{"scale": 1}, {"scale": 2}, {"scale": 3}]
    sw.run_sweep(_plan(tmp_path / "s", points))
    (tmp_path / "s" / "p0001" / sw.ROW_FILE).unlink()
    (tmp_path / "s" / "p0002").rename(tmp_path / "s" / "p0002.partial")
    (tmp_path / "s" / "p0002.partial" / "junk").write_text("left by a killed run")
    again = _plan(tmp_path / "s", points)
    assert sorted(again.done) == [0]
    assert not (tmp_path / "s" / "p0001").exists()  # removed by the plan
    rows = sw.run_sweep(again)
    assert [r["best.up"] for r in rows] == [3.0, 6.0, 9.0]
    assert not (tmp_path / "s" / "p0002.partial").exists()
    assert not (tmp_path / "s" / "p0002" / "junk").exists()
    assert (tmp_path / "s" / "p0001" / sw.ROW_FILE).is_file()


def test_plan_refuses_bad_folders_and_names_its_own(probe, tmp_path, monkeypatch):
    """No points, a foreign folder, another sweep, a scenario invalid everywhere: refused."""
    with pytest.raises(sw.SweepError, match="no points"):
        _plan(tmp_path / "none", [])
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "x.txt").write_text("mine")
    with pytest.raises(sw.SweepError, match="not a sweep folder"):
        _plan(tmp_path / "foreign", [{"scale": 1}])
    (tmp_path / "empty").mkdir()
    assert _plan(tmp_path / "empty", [{"scale": 1}]).sweep_dir == tmp_path / "empty"
    _plan(tmp_path / "s", [{"scale": 1}])
    with pytest.raises(sw.SweepError, match="holds another sweep"):
        _plan(tmp_path / "s", [{"scale": 2}])
    with pytest.raises(sw.SweepError, match="holds another sweep"):
        _plan(tmp_path / "s", [{"scale": 1}], overrides=["limit=1"])
    with pytest.raises(ScenarioError, match="scale") as info:
        _plan(tmp_path / "bad", [{"scale": -1}, {"scale": 0}])
    assert "-1" in str(info.value)  # the first point's issue
    assert not (tmp_path / "bad").exists()
    # an invalid first point does not stop the sweep: the name comes from a valid one
    plan = _plan(tmp_path / "mixed", [{"scale": -1}, {"name": "other"}])
    assert plan.sweep_id.startswith("other-sweep-")
    # no --out: runs/<name>-sweep-<hash>, the same for the same command
    monkeypatch.chdir(tmp_path)
    here = sw.plan_sweep(PROBE, [{"scale": 1}])
    assert here.sweep_dir == Path("runs") / here.sweep_id and (tmp_path / "runs").is_dir()
    a = sw.plan_sweep(PROBE, [{"scale": 1}], runs_dir=tmp_path / "runs")
    b = sw.plan_sweep(PROBE, [{"scale": 1}], runs_dir=tmp_path / "runs")
    c = sw.plan_sweep(PROBE, [{"scale": 1}], overrides=["limit=1"], runs_dir=tmp_path / "runs")
    assert a.sweep_dir == b.sweep_dir == tmp_path / "runs" / a.sweep_id != c.sweep_dir
    manifest = json.loads((a.sweep_dir / sw.MANIFEST).read_text())
    assert manifest["points"] == [{"scale": 1}] and manifest["overrides"] == []
    assert manifest["sweep_id"] == a.sweep_id and manifest["scenario"] == str(PROBE)
    assert a.sweep_id.endswith(manifest["hash"]) and len(manifest["hash"]) == 10


def test_jobs_carry_the_points_overrides_and_options(probe, tmp_path):
    """Each job: the sweep's --set first, then its point's; its own folder; the options."""
    points = sw.grid_points([sw.parse_grid("scale=1,2"), sw.parse_grid("verdict=fail,pass")])
    plan = sw.plan_sweep(
        PROBE,
        points,
        overrides=["limit=1.5", "verify.solutions=1"],
        out=tmp_path / "s",
        mcap=False,
        rerun=True,
    )
    assert [j.params for j in plan.jobs] == points
    job = plan.jobs[1]
    assert job.index == 1 and job.overrides == (
        "limit=1.5",
        "verify.solutions=1",
        "scale=1",
        'verdict="pass"',
    )
    assert job.run_dir == str((tmp_path / "s" / "p0001").resolve())
    assert (job.mcap, job.rerun, job.plots) == (False, True, True)
    assert job.scenario_text == PROBE.read_text() and job.scenario_file == str(PROBE)
    assert job.scenario_dir == str(PROBE.parent)
    assert [j.index for j in plan.todo] == [0, 1, 2, 3]
    wide = sw.plan_sweep(PROBE, [{"scale": 1}] * 10001, out=tmp_path / "w" / "deep")
    assert (wide.jobs[0].mcap, wide.jobs[0].rerun, wide.jobs[0].plots) == (True, False, True)
    assert wide.sweep_dir == tmp_path / "w" / "deep" and (wide.sweep_dir / "sweep.json").is_file()
    assert Path(wide.jobs[0].run_dir).name == "p00000"
    assert Path(wide.jobs[-1].run_dir).name == "p10000"
    row = sw.run_point(sw.PointJob(**(vars(job) | {"rerun": False})))
    assert (row["best.up"], row["best.down"]) == (1.0, 0.5)  # limit 1.5, scale 1
    assert row["passed"] is True and (row["scale"], row["verdict"]) == (1, "pass")
    assert "limit" not in row  # the sweep's own --set are not parameters
    assert (tmp_path / "s" / "p0001" / "result.json").is_file()
    assert not (tmp_path / "s" / "p0001" / "recording.mcap").exists()
    assert list((tmp_path / "s" / "p0001").glob("*.png"))  # plots=True


def test_grid_and_range_parsing_against_the_values_written():
    """--grid values as YAML, --range bounds strict; the points are the product / the box."""
    assert sw.parse_grid(" a.b = 1, 2.5 ,x,true,,null") == ("a.b", [1, 2.5, "x", True, None])
    assert sw.parse_grid("w=0.1") == ("w", [0.1])
    for bad in ("a", "a=", "=1", " =1", "a= , ", "a=1,{"):
        with pytest.raises(sw.SweepError, match="--grid"):
            sw.parse_grid(bad)
    assert sw.parse_range(" a = -1.5:2") == ("a", -1.5, 2.0)
    for bad in ("a=1", "a=2:1", "a=1:1", "a=x:1", "a=1:", "=0:1", "a0:1", "a=nan:1"):
        with pytest.raises(sw.SweepError, match="lo < hi"):
            sw.parse_range(bad)
    pts = sw.grid_points([("a", [1, 2, 3]), ("b", ["x", "y"]), ("c", [0])])
    assert len(pts) == 6 and pts[1] == {"a": 1, "b": "y", "c": 0}
    assert pts[-1] == {"a": 3, "b": "y", "c": 0}
    with pytest.raises(sw.SweepError, match="twice"):
        sw.grid_points([("a", [1]), ("a", [2])])
    assert sw.grid_points([]) == [{}]
    assert sw.overrides_of({"a": "x", "b": 0.5, "c": [1, 2], "d": True}) == [
        'a="x"',
        "b=0.5",
        "c=[1, 2]",
        "d=true",
    ]


def test_bad_arguments_are_named_in_the_message():
    """The errors say which argument is wrong and what was expected."""
    cases = [
        (lambda: sw.parse_grid("a"), "--grid a: expected a.b=v1,v2,..."),
        (lambda: sw.parse_grid("a= , "), "--grid a= , : no values"),
        (lambda: sw.parse_range("a=2:1"), "--range a=2:1: expected a.b=lo:hi with lo < hi"),
        (lambda: sw.grid_points([("a", [1]), ("a", [2])]), "a parameter is given twice"),
        (lambda: sw.random_points(1, [("a", 0, 1), ("a", 0, 1)], 0), "a parameter is given twice"),
    ]
    for call, message in cases:
        with pytest.raises(sw.SweepError) as info:
            call()
        assert str(info.value) == message
    with pytest.raises(sw.SweepError) as info:
        sw.parse_grid("a=1,{")
    assert str(info.value).startswith("--grid a=1,{: '{' is not a YAML value (")
    assert sw.parse_grid("a=b=c") == ("a", ["b=c"])  # the first '=' ends the name
    with pytest.raises(sw.SweepError):
        sw.parse_range("a==0:1")


def test_random_points_fill_the_box_reproducibly():
    """n points, uniform in each range (mean and spread), same seed same points."""
    ranges = [("a", 0.0, 1.0), ("b", -4.0, -2.0), ("c", 10.0, 10.5)]
    pts = sw.random_points(4000, ranges, seed=7)
    arr = np.array([[p["a"], p["b"], p["c"]] for p in pts])
    assert arr.shape == (4000, 3) and all(list(p) == ["a", "b", "c"] for p in pts[:3])
    assert all(type(v) is float for p in pts[:3] for v in p.values())
    lo, hi = np.array([0.0, -4.0, 10.0]), np.array([1.0, -2.0, 10.5])
    assert ((arr >= lo) & (arr <= hi)).all()
    # uniform on [lo, hi]: mean (lo+hi)/2, standard deviation (hi-lo)/sqrt(12)
    np.testing.assert_allclose((arr.mean(axis=0) - lo) / (hi - lo), 0.5, atol=0.02)
    np.testing.assert_allclose(arr.std(axis=0), (hi - lo) / 12**0.5, rtol=0.03)
    assert abs(np.corrcoef(arr.T)[0, 1]) < 0.05  # the columns are drawn independently
    assert sw.random_points(5, ranges, seed=7) == pts[:5]
    assert sw.random_points(5, ranges, seed=8) != pts[:5]
    assert len(sw.random_points(3, ranges[:1], seed=0)) == 3
    with pytest.raises(sw.SweepError, match="twice"):
        sw.random_points(2, [("a", 0, 1), ("a", 1, 2)], seed=0)


def test_table_orders_columns_and_turns_mixed_columns_into_text(tmp_path):
    """point, folder, params, status, ..., then time.* and worker sorted last; mixed types."""
    rows = [
        {"point": 1, "folder": "p1", "v": "bad", "status": "invalid", "worker": "h:2"},
        {"point": 0, "folder": "p0", "v": 0.5, "status": "ok", "time.b": 2.0, "best.f": 1.5},
        {"point": 2, "folder": "p2", "v": 2, "status": "ok", "time.a": 1.0, "skipped": True},
        {"point": 3, "folder": "p3", "v": None, "status": "failed"},
    ]
    df = sw.table(rows)
    kept = ["point", "folder", "v", "status", "best.f"]
    assert list(df.columns) == [*kept, "time.a", "time.b", "worker"]
    assert list(df["point"]) == [0, 1, 2, 3]
    assert list(df["v"][:3]) == ["0.5", "bad", "2"] and pd.isna(df["v"][3])  # not "None"
    two = sw.table([{"point": 0, "v": 0.5}, {"point": 1, "v": "bad"}])  # two kinds: text
    assert list(two["v"]) == ["0.5", "bad"]
    numbers = sw.table([{"point": 0, "v": 1, "w": True}, {"point": 1, "v": 0.5, "w": None}])
    assert list(numbers["v"]) == [1.0, 0.5] and numbers["w"].iloc[1] is None
    assert list(sw.without_timing(df).columns) == kept
    sw.write_table(tmp_path, rows)
    back = pd.read_parquet(tmp_path / "sweep.parquet")
    pd.testing.assert_frame_equal(back, df)
    csv = pd.read_csv(tmp_path / "sweep.csv", keep_default_na=False)
    assert list(csv.columns) == list(df.columns)
    assert list(csv["v"]) == ["0.5", "bad", "2", ""]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.csv", "sweep.parquet"]
    sw.write_table(tmp_path / "nothing", [])  # no rows: nothing written (no folder needed)


def test_a_dead_worker_is_a_failed_row_not_an_abort():
    """_collect: a future whose worker died (any exception) is a failed row for its job."""
    job = sw.PointJob(3, {"a": 1}, "", "f.yaml", None, (), "/x/p0003")
    dead: Future = Future()
    dead.set_exception(BrokenProcessPool("a process in the process pool was terminated"))
    row = sw._collect(dead, job)
    assert row == {
        "point": 3,
        "folder": "p0003",
        "a": 1,
        "status": "failed",
        "error": "worker: BrokenProcessPool: a process in the process pool was terminated",
    }
    other: Future = Future()
    other.set_exception(KeyError("lost"))
    assert sw._collect(other, job)["error"] == "worker: KeyError: 'lost'"
    fine: Future = Future()
    fine.set_result({"point": 3, "status": "ok"})
    assert sw._collect(fine, job) == {"point": 3, "status": "ok"}


def test_an_interrupted_sweep_writes_the_rows_it_has(probe, tmp_path):
    """Ctrl-C between points: the table holds the points done, and a rerun resumes."""
    points = [{"scale": 1}, {"scale": 2}, {"scale": 3}]
    plan = _plan(tmp_path / "s", points)

    def stop(row, done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(plan, on_row=stop)
    df = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    assert list(df["point"]) == [0, 1] and list(df["best.up"]) == [3.0, 6.0]
    assert (tmp_path / "s" / "sweep.png").is_file()
    again = _plan(tmp_path / "s", points)
    assert [j.index for j in again.todo] == [2]
    rows = sw.run_sweep(again)
    assert [r["best.up"] for r in rows] == [3.0, 6.0, 9.0]


def test_sweep_hash_tells_scenarios_overrides_and_points_apart():
    """A different scenario text, --set or point list names a different folder."""
    base = sw.sweep_hash("a: 1", ["x=1"], [{"p": 1}])
    assert base == sw.sweep_hash("a: 1", ["x=1"], [{"p": 1}]) and len(base) == 10
    others = {
        sw.sweep_hash("a: 2", ["x=1"], [{"p": 1}]),
        sw.sweep_hash("a: 1", ["x=2"], [{"p": 1}]),
        sw.sweep_hash("a: 1", ["x=1"], [{"p": 2}]),
        sw.sweep_hash("a: 1", ["x=1"], [{"p": 1}, {"p": 2}]),
    }
    assert base not in others and len(others) == 4
    assert sw.sweep_hash("", [], [{"a": 1, "b": 2}]) == sw.sweep_hash("", [], [{"b": 2, "a": 1}])
    dated = [{"d": datetime.date(2024, 1, 2)}]  # a value JSON has not: hashed as its text
    assert sw.sweep_hash("", [], dated) == sw.sweep_hash("", [], [{"d": "2024-01-02"}])


def test_a_point_run_twice_gives_its_stored_row_and_a_rowless_folder_is_run_again(probe, tmp_path):
    """run_point again (a Dask task recomputed after its worker died): the first row, the
    folder untouched; a completed folder without its row: run again, not FileExistsError."""
    plan = _plan(tmp_path / "s", [{"scale": 2}])
    job = plan.jobs[0]
    first = sw.run_point(job)
    result = Path(job.run_dir) / "result.json"
    mtime = result.stat().st_mtime_ns
    assert sw.run_point(job) == first
    assert result.stat().st_mtime_ns == mtime
    (Path(job.run_dir) / sw.ROW_FILE).unlink()
    again = sw.run_point(job)
    assert again["status"] == "ok" and (again["best.up"], again["best.down"]) == (6.0, 1.0)
    assert again["result_hash"] == first["result_hash"]
    assert result.stat().st_mtime_ns != mtime
    assert json.loads((Path(job.run_dir) / sw.ROW_FILE).read_text()) == again


@pytest.fixture
def forked(monkeypatch):
    """Pool workers forked from this process, which has everything imported: a real process
    pool that starts in a fraction of a second (`cosim sweep` spawns them)."""
    monkeypatch.setattr(sw, "POOL_START", "fork")


def test_a_local_pool_gives_the_in_process_table(probe, forked, tmp_path):
    """workers=2: points in other processes, the same table as one by one in this one."""
    points = [{"scale": s} for s in (1, 2, 3, 4)]
    pool = sw.run_sweep(_plan(tmp_path / "pool", points), workers=2)
    here = sw.run_sweep(_plan(tmp_path / "here", points), workers=1)
    assert [r["best.up"] for r in pool] == [3.0, 6.0, 9.0, 12.0]
    assert [r["best.down"] for r in pool] == [0.5, 1.0, 1.5, 2.0]
    me = f":{os.getpid()}"
    assert all(r["worker"].endswith(me) for r in here)
    assert not any(r["worker"].endswith(me) for r in pool)
    assert len({r["worker"] for r in pool}) <= 2  # one pool of two, not a process a point
    pd.testing.assert_frame_equal(
        sw.without_timing(sw.table(pool)), sw.without_timing(sw.table(here))
    )


def test_a_point_that_kills_its_pool_worker_is_the_only_failed_row(probe, forked, tmp_path):
    """os._exit in the evaluation (run folder started) or while the kind is made (none yet):
    those points fail, naming the dead worker; every other point is ok."""
    points = [{"scale": s} for s in (1, 2, 3, 4, 5, 6)]
    points[1] = {"scale": 2, "crash": "exit"}
    points[4] = {"scale": 5, "crash": "exit_early"}
    rows = sw.run_sweep(_plan(tmp_path / "s", points), workers=2)
    assert [r["status"] for r in rows] == ["ok", "failed", "ok", "ok", "failed", "ok"]
    for i in (1, 4):
        assert rows[i]["error"] == (
            "worker: BrokenProcessPool: A process in the process pool was terminated "
            "abruptly while the future was running or pending."
        )
        assert set(rows[i]) == {"point", "folder", "scale", "crash", "status", "error"}
    assert [rows[i]["best.up"] for i in (0, 2, 3, 5)] == [3.0, 9.0, 12.0, 18.0]
    names = sorted(p.name for p in (tmp_path / "s").iterdir() if p.is_dir())
    assert names == ["p0000", "p0001.partial", "p0002", "p0003", "p0005"]


def test_dask_gives_the_in_process_table(probe, tmp_path):
    """A Dask cluster (in this process, worker threads): the in-process table, hand values."""
    from dask.distributed import LocalCluster

    points = [{"scale": 2}, {"scale": 0.5, "limit": 1.5}, {"crash": "raise"}, {"scale": -1}]
    here = sw.run_sweep(_plan(tmp_path / "here", points))
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=":0"
    ) as cluster:
        seen: list[int] = []
        rows = sw.run_sweep(
            _plan(tmp_path / "dask", points),
            dask=cluster.scheduler_address,
            on_row=lambda row, done, total: seen.append(row["point"]),
        )
    assert sorted(seen) == [0, 1, 2, 3]
    assert all(r["worker"].endswith(f":{os.getpid()}") for r in rows)  # this cluster's
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "invalid"]
    assert (rows[0]["best.up"], rows[0]["best.down"]) == (6.0, 1.0)
    assert (rows[1]["best.up"], rows[1]["best.down"]) == (0.5, 0.25)
    pd.testing.assert_frame_equal(
        sw.without_timing(sw.table(rows)), sw.without_timing(sw.table(here))
    )


def test_names_others_rely_on():
    """The row file, the manifest and the Zenoh topic are read by other programs."""
    assert (sw.ROW_FILE, sw.MANIFEST, sw.ZENOH_TOPIC) == (
        "sweep_row.json",
        "sweep.json",
        "/sweep/point",
    )
    assert (sw.TIMING_PREFIX, sw.TIMING_COLUMNS, sw.POOL_START) == ("time.", ("worker",), "spawn")


def test_a_ctrl_c_in_a_point_stops_the_sweep_and_the_times_are_its_own(probe, tmp_path):
    """KeyboardInterrupt in a point is not a failed row: it stops the sweep. A row's
    wall and CPU times lie within the time its run took, on this host and process."""
    plan = _plan(tmp_path / "s", [{"crash": "interrupt"}, {"scale": 2}])
    with pytest.raises(KeyboardInterrupt):
        sw.run_point(plan.jobs[0])
    t0, c0 = time.perf_counter(), time.process_time()
    row = sw.run_point(plan.jobs[1])
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert 0 < row["time.wall_s"] <= wall and 0 < row["time.cpu_s"] <= cpu
    assert row["worker"] == f"{socket.gethostname()}:{os.getpid()}"
    t0, c0 = time.perf_counter(), time.process_time()
    bad_job = vars(plan.jobs[1]) | {"overrides": ("scale=-1",), "run_dir": str(tmp_path / "b")}
    bad = sw.run_point(sw.PointJob(**bad_job))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert bad["status"] == "invalid"
    assert 0 < bad["time.wall_s"] <= wall and 0 < bad["time.cpu_s"] <= cpu


def test_a_grid_value_json_has_not_is_kept_as_its_text(probe, tmp_path):
    """A YAML date in --grid (description=2024-01-02): its text, in the override, the row,
    the manifest and the table."""
    points = sw.grid_points([sw.parse_grid("description=2024-01-02,2024-01-03")])
    assert points == [{"description": "2024-01-02"}, {"description": "2024-01-03"}]
    assert sw.overrides_of(points[0]) == ['description="2024-01-02"']
    rows = sw.run_sweep(_plan(tmp_path / "s", points))
    manifest = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert manifest["points"] == points
    assert [r["status"] for r in rows] == ["ok", "ok"] and rows[0]["best.up"] == 3.0
    df = pd.read_parquet(tmp_path / "s" / "sweep.parquet")
    assert list(df["description"]) == ["2024-01-02", "2024-01-03"]
