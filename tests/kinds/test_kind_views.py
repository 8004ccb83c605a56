"""What the built-in kinds ask of the Rerun view (their `views()`), and the swarm scene's
colours and labels: a reviewer must tell robots, active robots, object, obstacles and goal
apart on the viewer's dark background."""

from __future__ import annotations

import colorsys
import itertools
from pathlib import Path

import numpy as np
import pytest

from bridge import schemas
from sim.core import registry
from sim.core.kind import Axis
from sim.core.problem import Objective
from sim.core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))


def kind_of(path: Path):
    config = load_scenario(path)
    return registry.kind_class(config.kind)(config)


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_views_fit_the_schema_and_name_the_kinds_own_leaves(path: Path):
    kind = kind_of(path)
    views = kind.views()
    assert schemas.errors("cosim.Views", views.to_json()) == []
    root = kind.state_topic.strip("/")
    names = [p.name for p in views.plots]
    assert len(names) == len(set(names))
    for plot in views.plots:
        for series in plot.series:
            assert series.path.startswith(root + "/"), series
            assert series.name, f"{plot.name}: {series.path} has no legend name"
        if plot.states is None:
            assert "[" in plot.name, f"{plot.name!r}: a plot names its unit"
    lanes = [s.path for p in views.plots if p.states is not None for s in p.series]
    assert f"{root}/solution" in lanes or f"{root}/phase" in lanes
    assert not any(s.path.endswith("/t") for p in views.plots for s in p.series)
    if kind.problem is not None:
        assert [a.name for a in views.objectives] == [o.name for o in kind.problem.objectives]
        for x, y in views.pareto:
            assert {x, y} <= {a.name for a in views.objectives}


def test_objective_axes_show_radians_in_degrees():
    a = Axis.of(Objective("angle_sum", "min", "rad", "sum of angles"))
    assert (a.unit, a.title, a.sense) == ("deg", "sum of angles [deg]", "min")
    assert a.scale == pytest.approx(180 / np.pi)
    assert Axis.of(Objective("area", "max", "m^2")).title == "area [m²]"


def _record(active: list[bool]) -> dict:
    robots = [
        {"id": f"r{i}", "pose": [0.5 * i, 0.0, 0.3], "wheel_speeds": [2.0, 2.5], "active": a}
        for i, a in enumerate(active)
    ]
    return {
        "object": {"pose": [0.0, 1.0, 0.0]},
        "robots": robots,
        "obstacles": [{"position": [2.0, 2.0], "radius": 0.25}],
    }


def _rgb(c: dict) -> tuple[float, float, float]:
    return (c["r"], c["g"], c["b"])


def test_swarm_scene_separates_robots_object_obstacles_and_goal():
    kind = kind_of(ROOT / "scenarios" / "capture_and_push.yaml")
    scene = kind.scene_builder().scene(_record([True, False, False]), 0)
    entities = {e["id"]: e for e in scene["entities"]}
    assert [e["id"] for e in scene["entities"]][-1] == "robots"  # drawn last, on top
    robots = entities["robots"]["spheres"]
    colours = {
        "active robot": _rgb(robots[0]["color"]),
        "robot": _rgb(robots[1]["color"]),
        "object": _rgb(entities["object"]["lines"][0]["color"]),
        "obstacle": _rgb(entities["obstacles"]["spheres"][0]["color"]),
        "goal": _rgb(entities["goal"]["lines"][0]["color"]),
    }
    for name, c in colours.items():
        assert colorsys.rgb_to_hls(*c)[1] >= 0.4, f"{name} is too dark on black: {c}"
    for (a, ca), (b, cb) in itertools.combinations(colours.items(), 2):
        assert np.abs(np.subtract(ca, cb)).max() >= 0.25, f"{a} and {b} look alike"
    labels = {t["text"] for e in scene["entities"] for t in e.get("texts", [])}
    assert {"r0", "r1", "r2", "goal", "obstacle", "object"} <= labels
    assert set(kind.views().focus) >= {"robots", "object", "goal", "obstacles"}
    assert "arena" not in kind.views().focus
