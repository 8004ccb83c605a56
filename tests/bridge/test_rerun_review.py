"""What the second review asked of the Rerun views, on synthetic streams read back with Rerun's
reader: outcome colours on the solution lane and the Pareto points, numbers from the frames'
`first`, no degenerate optimisation views (no generation-against-generation plot, no empty
grid cell, no one-point chart), the walk's per-step chart, a plot column of short plots."""

from __future__ import annotations

from pathlib import Path

from bridge.rerun_optim import FAILED, PASSED
from sim.core.frames import Frame
from sim.core.kind import Axis, Plot, Series, State, StepChart, Views, spread_pairs
from tests.bridge.test_rerun_blueprint import _static, _write, blueprint, check_blueprint
from tools import synthetic


def _rgba(rgb: tuple[int, int, int], darker: bool = False) -> int:
    r, g, b = (round(c * 0.7) for c in rgb) if darker else rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def _views(**kw) -> Frame:
    return Frame("/views", "cosim.Views", 0, Views(**kw).to_json())


def _solutions(stage: str, first: int, points: list[tuple[float, float]]) -> Frame:
    sols = [
        {"objectives": {"force": a, "effort": b}, "feasible": True, "stage": stage}
        for a, b in points
    ]
    data = {"stage": stage, "first": first, "solutions": sols}
    return Frame("/optim/solutions", "cosim.Solutions", 3, data)


def _state(t: int, solution: int) -> Frame:
    return Frame("/k/state", "cosim.State", t, {"solution": solution, "x": 0.1 * t})


def _verified(index: int, passed: bool, t: int) -> Frame:
    data = {"solution": index, "passed": passed, "reason": "", "t_start": 0.0, "t_end": t}
    return Frame("/verification", "cosim.Verification", t, data)


def test_spread_pairs_use_every_objective_about_equally():
    assert spread_pairs(["f1", "f2", "f3", "f4"]) == (
        ("f1", "f2"),
        ("f3", "f4"),
        ("f1", "f3"),
        ("f2", "f4"),
    )
    assert spread_pairs(["a", "b"]) == (("a", "b"),)
    assert len(spread_pairs(["a", "b", "c", "d", "e", "f"])) == 4


def test_outcomes_colour_the_lane_and_the_points_numbered_by_first(tmp_path: Path):
    """Solutions 7 and 8 (a batch that says it starts at 7, after frames of other stages that
    arrived later) simulated: 7 held, 8 slipped."""
    lane = Plot(
        "solution", (Series("k/state/solution", "solution"),), states=(State("*", "s{value}"),)
    )
    views = _views(
        plots=(lane, Plot("x [m]", ("k/state/x",))),
        objectives=(Axis("force", "force"), Axis("effort", "effort")),
        pareto=(("force", "effort"),),
        solution="k/state/solution",
        outcomes=("held", "slipped"),
    )
    frames = [views, *(synthetic.generation(g) for g in range(4))]
    frames += [_solutions("ga", 0, [(0.1 * k, 1 - 0.1 * k) for k in range(7)])]
    frames += [
        _solutions("single", 9, [(0.5, 0.5)]),
        _solutions("refined", 7, [(0.2, 0.6), (0.6, 0.2)]),
    ]
    for n, index in enumerate((7, 8)):
        frames += [_state(10 * n + k, index) for k in range(10)]
        frames.append(_verified(index, index == 7, 10 * n + 9))
    path = _write(tmp_path / "o.rrd", frames)
    check_blueprint(path)
    static = _static(path)
    config = static["k/state/solution"]
    assert config["StateConfiguration:values"] == ["7", "8"]
    assert config["StateConfiguration:labels"] == ["s7 (held)", "s8 (slipped)"]
    assert config["StateConfiguration:colors"] == [_rgba(PASSED, True), _rgba(FAILED)]
    chart = "optim/pareto/force-effort/chart"
    assert static[f"{chart}/passed"]["Points2D:labels"] == ["#7 held"]
    assert static[f"{chart}/failed"]["Points2D:labels"] == ["#8 slipped"]
    assert static[f"{chart}/single"]["Points2D:labels"] == ["#9"]
    assert f"{chart}/refined" not in static  # both refined ones were simulated
    legend = static[f"{chart}/legend"]["Points2D:labels"]
    assert {"simulated: held", "simulated: slipped"} <= set(legend)


def test_no_generation_against_generation_and_the_quality_is_a_chart(tmp_path: Path):
    frames = [*(synthetic.generation(g) for g in range(5))]
    frames += [
        Frame("/optim/quality", "cosim.Quality", g, {"generation": g, "hv_ratio": 0.5 + 0.1 * g})
        for g in range(5)
    ]
    path = _write(tmp_path / "q.rrd", frames)
    views, _, _ = blueprint(path)
    assert not [v for v in views if v.kind == "TimeSeries" and "quality" in v.origin]
    (share,) = [v for v in views if v.origin == "optim/convergence/hv_ratio"]
    assert "exact front" in share.name
    static = _static(path)
    titles = static["optim/convergence/hv_ratio/chart/titles"]["Points2D:labels"]
    assert titles == ["generation →", "↑ share [%]"]


def _containers(path: Path, kind: int) -> list[int]:
    """Number of children of every container of one kind (1 tabs, 2 horizontal, 3 vertical,
    4 grid) in the blueprint."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    (store,) = reader.blueprints()
    counts = {}
    for c in reader.stream(store=store):
        batch = c.to_record_batch()
        if "ContainerBlueprint:contents" in batch.schema.names:
            contents = batch.column("ContainerBlueprint:contents").to_pylist()[-1]
            kinds = batch.column("ContainerBlueprint:container_kind").to_pylist()[-1]
            counts[c.entity_path] = (kinds[0] if kinds else None, len(contents or []))
    return [n for k, n in counts.values() if k == kind]


def test_three_or_more_charts_leave_no_empty_cell(tmp_path: Path):
    """Four objectives: four Pareto projections in rows of two, five other charts in rows of
    two and one alone; no grid (a grid of two columns leaves a cell empty for odd counts)."""
    names = ("f1", "f2", "f3", "f4")
    frames = [
        _views(objectives=tuple(Axis(n, n, "m") for n in names), pareto=spread_pairs(list(names)))
    ]
    for g in range(4):
        front = [[k, 4 - k, 1 + k, 2 + g] for k in range(4)]
        data = {
            "generation": g,
            "objectives": list(names),
            "front": front,
            "best": {n: 1.0 + g for n in names},
            "feasible": 3 + g,
        }
        frames.append(Frame("/optim/generation", "cosim.Generation", g, data))
    path = _write(tmp_path / "g.rrd", frames)
    views, _, _ = blueprint(path)
    pareto = [v for v in views if v.name.startswith("Pareto")]
    assert len(pareto) == 4
    assert {v.origin for v in pareto} >= {"optim/pareto/f1-f2", "optim/pareto/f3-f4"}
    assert _containers(path, 4) == []  # no grid


def test_a_walk_shows_its_step_chart_not_one_generation(tmp_path: Path):
    """A warm start is one generation 0: no convergence chart of one point; the refined
    solution's footsteps are a chart of work per footstep, violated steps marked."""
    step = StepChart("steps", "work", "work of the footstep's NLP", "J", "footstep")
    frames = [_views(objectives=(Axis("work", "work", "J"),), steps=(step,))]
    frames.append(
        Frame(
            "/optim/generation",
            "cosim.Generation",
            0,
            {"generation": 0, "objectives": ["work"], "front": [[9.0]], "best": {"work": 9.0}},
        )
    )
    steps = [{"work": w, "feasible": k != 2} for k, w in enumerate((3.0, 2.5, 4.0, 2.0))]
    sol = {"objectives": {"work": 11.5}, "feasible": True, "stage": "refined", "steps": steps}
    frames.append(
        Frame(
            "/optim/solutions",
            "cosim.Solutions",
            0,
            {"stage": "refined", "first": 1, "solutions": [sol]},
        )
    )
    frames.append(_verified(1, False, 5))
    path = _write(tmp_path / "w.rrd", frames)
    views, _, _ = blueprint(path)
    optim = [v for v in views if v.tab.startswith("optimisation")]
    assert [v.origin for v in optim] == ["optim/steps/steps0"]
    static = _static(path)
    root = "optim/steps/steps0/chart"
    assert static[f"{root}/titles"]["Points2D:labels"] == [
        "footstep →",
        "↑ work of the footstep's NLP [J]",
    ]
    colours = static[f"{root}/solution_1"]["Points2D:colors"]
    assert colours.count(_rgba(FAILED)) == 1 and colours[2] == _rgba(FAILED)
    assert static[f"{root}/solution_labels"]["Points2D:labels"] == ["#1 failed"]


def test_the_plot_column_has_lanes_on_top_and_short_plots_in_pages(tmp_path: Path):
    """Six joints: two plots of three; more plots than a page holds go on tabs; every series
    of a split plot keeps its own colour."""
    lane = Plot("stance", (Series("k/state/stance", "stance"),), states=(State("*", "{value}"),))
    joints = Plot("joint angles [rad]", tuple(Series(f"k/state/q/{j}", f"j{j}") for j in range(6)))
    more = tuple(Plot(f"p{n} [m]", (Series(f"k/state/p{n}", "p"),)) for n in range(4))
    frames = [_views(plots=(lane, joints, *more))]
    for t in range(5):
        data = {"stance": "left" if t < 3 else "right", "q": [0.1 * j + t for j in range(6)]}
        data |= {f"p{n}": float(n + t) for n in range(4)}
        frames.append(Frame("/k/state", "cosim.State", t, data))
    path = _write(tmp_path / "c.rrd", frames)
    views, _, _ = blueprint(path)
    series = [v for v in views if v.kind == "TimeSeries"]
    names = {v.name for v in series}
    assert {"joint angles [rad] (1/2)", "joint angles [rad] (2/2)"} <= names
    assert all(len(v.queries) <= 4 for v in series)
    static = _static(path)
    colours = [static[f"k/state/q/{j}"]["SeriesLines:colors"][0] for j in range(6)]
    assert len(set(colours)) == 6
    assert any(v.kind == "StateTimeline" for v in views)
    assert _containers(path, 1) == [2]  # six plot views: two pages of tabs under the lane
