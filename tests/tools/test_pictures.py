"""The pictures a run writes, checked as a reader looks at them: no text cut off at the
border or running into other text, panels named by their row in the summary table, angles in
degrees, axes labelled, robots named, no empty panels. Built from real (small) runs."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure
from matplotlib.text import Text

from tools import plots
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]
GRASP = ["ga.population=40", "ga.generations=15", "refine.solutions=4", "verify.solutions=4"]


def _texts(fig: Figure) -> list[Text]:
    """The texts a reader sees (tick labels are placed by matplotlib's layout: not ours)."""
    fig.canvas.draw()
    ticks = {id(t) for ax in fig.axes for t in ax.get_xticklabels() + ax.get_yticklabels()}
    return [
        t
        for t in fig.findobj(Text)
        if t.get_visible() and t.get_text().strip() and id(t) not in ticks
    ]


def _inside_and_apart(fig: Figure, apart: list[Text]) -> None:
    """Every text lies inside the figure; the texts in `apart` do not overlap each other."""
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    for t in _texts(fig):
        e = t.get_window_extent(renderer)
        assert e.x0 >= box.x0 - 1 and e.x1 <= box.x1 + 1, f"cut off left/right: {t.get_text()!r}"
        assert e.y0 >= box.y0 - 1 and e.y1 <= box.y1 + 1, f"cut off top/bottom: {t.get_text()!r}"
    for a, b in itertools.combinations(apart, 2):
        ea, eb = a.get_window_extent(renderer), b.get_window_extent(renderer)
        assert not ea.overlaps(eb), f"{a.get_text()!r} runs into {b.get_text()!r}"


def _run(tmp_path: Path, scenario: str, sets: list[str]):
    options = RunOptions(out=tmp_path / "run", overrides=sets, rerun=False, mcap=False, plots=False)
    return run_scenario(ROOT / "scenarios" / scenario, options)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["grasp_form_star.yaml", "grasp_force_triangle.yaml"])
def test_grasp_panels_are_named_by_table_row_in_degrees_and_nothing_is_cut(
    tmp_path: Path, scenario: str
) -> None:
    from sim.kinds.grasp.figures import grasps_figure

    run = _run(tmp_path, scenario, GRASP)
    kind, sols = run.kind, run.result["solutions"]
    focus = None if kind.config.closure == "form" else kind.problem.focus_point
    fig = grasps_figure(sols, kind.describe(), kind.problem.objectives, focus)
    checked = [i for i, s in enumerate(sols) if s.get("verification")]
    titles = [ax.title for ax in fig.axes if ax.get_title()]
    assert [int(re.match(r"#(\d+) ", t.get_text()).group(1)) for t in titles] == checked
    labels = [ax.xaxis.label for ax in fig.axes if ax.get_title()]
    words = " ".join(t.get_text() for t in _texts(fig))
    assert "rad" not in words and "angle sum" in words and "°" in words
    _inside_and_apart(fig, titles + labels + [fig._suptitle])
    plt.close(fig)
    # the Pareto picture names the same rows; the convergence one labels every axis
    fig = plots.pareto_figure(kind.problem.objectives, sols, kind.pareto_axes)
    marks = {t.get_text() for t in _texts(fig) if t.get_text().startswith("#")}
    assert {f"#{i}" for i in checked} <= marks
    plt.close(fig)


def test_convergence_without_a_feasible_value_plots_the_least_violation() -> None:
    """A GA that never reached feasible (the biped's, which IPOPT then repairs) shows how
    close it came, not an empty panel with a note."""
    from sim.core.problem import Objective

    cv = [0.9, 0.4, 0.4, 0.1]
    history = [{"generation": g, "best": {}, "cv_min": c} for g, c in enumerate(cv)]
    fig = plots.convergence_figure([Objective("work", "min", "J")], history)
    (ax,) = fig.axes
    assert list(ax.lines[0].get_ydata()) == cv
    assert "no feasible" in ax.get_title() and "violation" in ax.get_ylabel()
    _inside_and_apart(fig, [ax.title, ax.yaxis.label])
    plt.close(fig)


@pytest.mark.slow
def test_convergence_names_objectives_and_units_and_has_no_empty_panel(tmp_path: Path) -> None:
    from bridge.mcap_read import read_frames

    sets = ["ga.population=20", "ga.generations=5", "verify.solutions=0"]
    runs = {}
    for name in ("grasp_form_rectangle.yaml", "swarm_capture.yaml"):
        out = tmp_path / name
        options = RunOptions(out=out, overrides=sets, rerun=False, plots=False)
        runs[name] = run_scenario(ROOT / "scenarios" / name, options)
    for name, run in runs.items():
        history = [
            f.data
            for f in read_frames(run.run_dir / "recording.mcap")
            if f.topic == "/optim/generation"
        ]
        objectives = run.kind.problem.objectives
        fig = plots.convergence_figure(objectives, history)
        assert len(fig.axes) == len(objectives) + (len(objectives) > 1), name
        for ax in fig.axes:
            assert ax.get_xlabel() == "generation" and ax.get_ylabel(), name
            assert not any(o.name in ax.get_title() for o in objectives), ax.get_title()
            assert ax.lines and np.isfinite(ax.lines[0].get_ydata()).any(), name
        units = " ".join(ax.get_ylabel() for ax in fig.axes)
        assert ("[deg]" in units and "[m]" in units) if len(objectives) > 1 else "[m]" in units
        _inside_and_apart(fig, [ax.title for ax in fig.axes])
        plt.close(fig)


@pytest.mark.slow
def test_arena_and_push_name_robots_mark_starts_capture_and_phases(tmp_path: Path) -> None:
    from sim.kinds.swarm.figures import ObstacleDrawing, arena_figure, push_progress_figure
    from sim.kinds.swarm.kind import _motion

    run = _run(tmp_path, "capture_and_push.yaml", ["sim.duration=10"])
    kind = run.kind
    c, records = kind.config, kind.last_records
    caught = kind.last["summary"]["capture_time"]
    assert caught is not None
    obstacles = [ObstacleDrawing(ob.path(), ob.radius, _motion(ob)) for ob in c.obstacles]
    fig = arena_figure(records, c.object.vertices, c.robots.radius, kind._goal(), obstacles, caught)
    words = [t.get_text() for t in _texts(fig)]
    n = len(records[0]["robots"])
    for j in range(n):
        assert words.count(f"r{j}") == 2, words  # at its start and at its end
    legend = " ".join(words)
    assert f"captured at {caught:.1f} s" in legend and "object start" in legend
    assert "obstacle 0: circles" in legend and "counter-clockwise" in legend
    # trimmed: the axes show what is drawn with a margin, not the whole arena
    ax = fig.axes[0]
    poses = np.array([[rb["pose"][:2] for rb in r["robots"]] for r in records]).reshape(-1, 2)
    assert ax.get_xlim()[1] - ax.get_xlim()[0] < c.arena.width
    assert ax.get_xlim()[0] <= poses[:, 0].min() and ax.get_xlim()[1] >= poses[:, 0].max()
    _inside_and_apart(fig, [t for t in _texts(fig) if t.get_text().startswith("r")])
    plt.close(fig)

    fig = push_progress_figure(records, c.goal.tolerance, caught)
    words = [t.get_text() for t in _texts(fig)]
    assert {"approach", "close in", "push"} <= set(words), words
    assert f"captured at {caught:.1f} s" in words
    fig.canvas.draw()
    assert [t.get_text() for t in fig.axes[1].get_yticklabels()] == [f"r{j}" for j in range(n)]
    _inside_and_apart(
        fig, [t for t in _texts(fig) if t.get_text() in {"approach", "close in", "push"}]
    )
    plt.close(fig)
