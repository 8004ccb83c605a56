"""Sweep tables and picture name each objective's unit (from the points' result.json), and
the CLI's sweep progress: timed from the first point, skipped points named, bad --grid
values reported as --grid."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from tools import cli
from tools import sweep as sw
from tools.sweep_plot import figure

ROOT = Path(__file__).resolve().parents[2]
GRASP = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
QUICK = ["ga.population=8", "ga.generations=3", "refine.solutions=0", "verify.solutions=0"]
GRASP_OBJECTIVES = [
    {"name": "moment_sum", "sense": "max", "unit": "m", "label": "moment sum"},
    {"name": "angle_sum", "sense": "min", "unit": "rad", "label": "angle sum"},
]


def _rows(tmp: Path) -> list[dict]:
    rows = []
    for i, (m, a) in enumerate([(0.2, 0.5), (0.3, 1.0)]):
        folder = tmp / f"p{i:04d}"
        folder.mkdir(parents=True)
        (folder / "result.json").write_text(json.dumps({"objectives": GRASP_OBJECTIVES}))
        rows.append(
            {"point": i, "folder": folder.name, "n": 24 + 8 * i, "status": "ok"}
            | {"best.moment_sum": m, "best.angle_sum": a}
        )
    return rows


def test_the_tables_name_each_objective_with_its_si_unit(tmp_path):
    rows = _rows(tmp_path)
    objectives = sw.objectives_of(tmp_path, rows)
    assert [o["unit"] for o in objectives] == ["m", "rad"]
    sw.write_table(tmp_path, rows, objectives)
    csv = pd.read_csv(tmp_path / "sweep.csv")
    assert list(csv["best.angle_sum [rad]"]) == [0.5, 1.0]  # SI, as result.json
    assert list(csv["best.moment_sum [m]"]) == [0.2, 0.3]
    assert "best.angle_sum [rad]" in pd.read_parquet(tmp_path / "sweep.parquet").columns


def test_the_picture_shows_radians_in_degrees_with_the_unit_on_the_axis(tmp_path):
    rows = _rows(tmp_path)
    fig = figure(rows, ["n"], sw.objectives_of(tmp_path, rows))
    labels = {ax.get_ylabel(): ax for ax in fig.axes if ax.get_ylabel()}
    assert set(labels) == {"best angle sum [deg]", "best moment sum [m]"}
    ys = sorted(labels["best angle sum [deg]"].collections[0].get_offsets()[:, 1])
    assert ys == pytest.approx([math.degrees(0.5), math.degrees(1.0)])
    ys = sorted(labels["best moment sum [m]"].collections[0].get_offsets()[:, 1])
    assert ys == pytest.approx([0.2, 0.3])


@pytest.mark.slow
def test_a_grasp_sweep_writes_the_units_of_its_result_json(tmp_path):
    plan = sw.plan_sweep(GRASP, [{"boundary_points": 24}], overrides=QUICK, out=tmp_path / "s")
    sw.run_sweep(plan)
    header = (tmp_path / "s" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert {"best.moment_sum [m]", "best.angle_sum [rad]"} <= set(header)


def test_a_bad_grid_value_is_reported_as_grid_not_set(tmp_path):
    res = CliRunner().invoke(
        cli.app,
        ["sweep", str(GRASP), "--grid", "boundary_points=x=1", "--out", str(tmp_path / "s")],
    )
    assert res.exit_code == 2
    assert '--grid boundary_points="x=1"' in res.output and "--set" not in res.output


class _Recorder:
    def __init__(self, events: list) -> None:
        self.events = events

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def __call__(self, stage: str, done: int, total: int) -> None:
        self.events.append(("progress", done, total))


def test_sweep_progress_starts_before_the_first_point_and_skips_are_named(
    probe, tmp_path, monkeypatch
):
    events: list = []
    monkeypatch.setattr(cli, "_progress_display", lambda: _Recorder(events))
    real = sw.run_point

    def run_point(job):
        events.append(("point", job.index))
        return real(job)

    monkeypatch.setattr(sw, "run_point", run_point)
    args = ["sweep", str(probe), "--grid", "scale=1,2", "--no-mcap", "--no-plots"]
    args += ["--out", str(tmp_path / "s")]
    res = CliRunner().invoke(cli.app, args)
    assert res.exit_code == 0, res.output
    # the clock (the first call) starts before the first point runs, not when it ends
    want = [("progress", 0, 2), ("point", 0), ("progress", 1, 2), ("point", 1)]
    assert events == [*want, ("progress", 2, 2)]
    events.clear()
    res = CliRunner().invoke(cli.app, args)  # resumed: nothing runs, nothing is timed
    assert res.exit_code == 0, res.output
    assert events == []
    assert "skipping 2 point(s) done before (p0000, p0001)" in " ".join(res.output.split())
