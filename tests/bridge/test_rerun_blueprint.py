"""The Rerun blueprint as a reviewer opens it, read back from the .rrd with the official reader:
every view shows entities that have data, no time-series view carries more than a dozen
series, the optimisation tab reads on either timeline; for every scenario (tiny budgets) and
for synthetic streams."""

from __future__ import annotations

import math
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from bridge import rerun_chart
from bridge.replay import replay_to_rerun
from bridge.rerun_sink import RerunSink
from sim.core.frames import Frame
from sim.core.kind import Axis, Plot, Series, State, Views
from sim.core.problem import Objective
from sim.core.scenario import load_scenario
from tests.conftest import every_scenario
from tools import synthetic

ROOT = Path(__file__).resolve().parents[2]
MAX_SERIES = 12

#: what an entity must carry for a view of each class to show it
_SPATIAL = (":positions", ":strips", ":vectors", ":centers", ":vertex_positions")
_NEEDS = {
    "TimeSeries": lambda names: "Scalars:scalars" in names,
    "StateTimeline": lambda names: "StateChange:state" in names,
    "TextLog": lambda names: "TextLog:text" in names,
    "2D": lambda names: any(n.endswith(_SPATIAL) for n in names),
    "3D": lambda names: any(n.endswith(_SPATIAL) for n in names),
}


@dataclass
class Data:
    """What one entity holds: component names, and on which timelines (`static` for none)."""

    components: set[str] = field(default_factory=set)
    timelines: set[str] = field(default_factory=set)
    scalar_width: int = 0


@dataclass
class View:
    kind: str
    name: str
    origin: str
    queries: list[str]
    tab: str = ""


def recording(path: Path) -> dict[str, Data]:
    out: dict[str, Data] = {}
    for c in RrdReader(path).stream():
        batch = c.to_record_batch()
        names = {n for n in batch.schema.names if ":" in n}
        data = out.setdefault(c.entity_path.strip("/"), Data())
        data.components |= names
        data.timelines |= {"static"} if c.is_static else set(c.timeline_names)
        if "Scalars:scalars" in names:
            widths = [len(v or []) for v in batch.column("Scalars:scalars").to_pylist()]
            data.scalar_width = max([data.scalar_width, *widths])
    return out


def blueprint(path: Path) -> tuple[list[View], str | None, list[str]]:
    """(views with the tab they sit in, the time panel's timeline, tab names in order)."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    last: dict[str, dict[str, list]] = {}
    for c in reader.stream(store=store):
        batch = c.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                values = batch.column(name).to_pylist()
                last.setdefault(c.entity_path.strip("/"), {})[name] = values[-1]
    views = {}
    for path_, comps in last.items():
        if "ViewBlueprint:class_identifier" in comps:
            queries = last.get(f"{path_}/ViewContents", {}).get("ViewContents:query")
            views[path_] = View(
                comps["ViewBlueprint:class_identifier"][0],
                comps["ViewBlueprint:display_name"][0],
                comps["ViewBlueprint:space_origin"][0],
                list(queries or ["$origin/**"]),
            )

    def walk(node: str, tab: str) -> None:
        if node in views:
            views[node].tab = tab
            return
        for child in last.get(node, {}).get("ContainerBlueprint:contents") or []:
            walk(child, tab)

    (raw,) = last["viewport"]["ViewportBlueprint:root_container"]
    root = f"container/{uuid.UUID(bytes=bytes(raw))}"
    tabs: list[str] = []
    root_comps = last.get(root, {})
    if root_comps.get("ContainerBlueprint:container_kind") == [1]:  # Tabs
        for child in root_comps.get("ContainerBlueprint:contents") or []:
            name = (last.get(child, {}).get("ContainerBlueprint:display_name") or [""])[0]
            tabs.append(name)
            walk(child, name)
    else:
        name = (root_comps.get("ContainerBlueprint:display_name") or [""])[0]
        tabs.append(name)
        walk(root, name)
    timeline = (last.get("time_panel", {}).get("TimePanelBlueprint:timeline") or [None])[0]
    return list(views.values()), timeline, tabs


def expand(query: str, origin: str) -> tuple[bool, str, bool]:
    """(include?, entity path or prefix, subtree?) of one line of a view's contents."""
    query = query.strip()
    include = not query.startswith("-")
    query = query.lstrip("+- ").replace("$origin", origin.strip("/")).strip("/")
    if query.endswith("/**") or query == "**":
        return include, query[:-3].rstrip("/") if query != "**" else "", True
    return include, query, False


def matches(entity: str, target: str, subtree: bool) -> bool:
    if not subtree:
        return entity == target
    return not target or entity == target or entity.startswith(target + "/")


def shown(view: View, data: dict[str, Data]) -> dict[str, set[str]]:
    """Each include line of the view's contents -> the entities it shows that have data."""
    needs = _NEEDS.get(view.kind, lambda names: bool(names))
    lines = [expand(q, view.origin) for q in view.queries]
    excluded = [(t, s) for inc, t, s in lines if not inc]
    out: dict[str, set[str]] = {}
    for include, target, subtree in lines:
        if not include:
            continue
        out[target + ("/**" if subtree else "")] = {
            e
            for e, d in data.items()
            if matches(e, target, subtree)
            and needs(d.components)
            and not any(matches(e, t, s) for t, s in excluded)
        }
    return out


def check_blueprint(path: Path) -> tuple[list[View], dict[str, Data]]:
    """The checks every recording must pass; returns what it read for more specific ones."""
    data = recording(path)
    views, timeline, tabs = blueprint(path)
    assert views, "the blueprint shows nothing"
    for view in views:
        assert "*" not in "".join(q.replace("/**", "") for q in view.queries), view
        found = shown(view, data)
        for query, entities in found.items():
            assert entities, f"{view.kind} view {view.name!r}: {query} matches no data"
        every = set().union(*found.values())
        if view.kind == "TimeSeries":
            series = sum(max(1, data[e].scalar_width) for e in every)
            assert series <= MAX_SERIES, f"{view.name!r} plots {series} series"
        if view.tab.startswith("optimisation"):
            # opened while the time panel is on sim_time: static content, never empty
            assert any("static" in data[e].timelines for e in every), view.name
        elif view.tab.startswith("simulation") and view.kind != "TextLog":
            assert any(data[e].timelines & {"sim_time", "static"} for e in every), view.name
    if any(v.tab.startswith("simulation") for v in views):
        assert timeline == "sim_time" and tabs[0].startswith("simulation")
    names = [v.name for v in views]
    assert len(names) == len(set(names)), names
    return views, data


def scene_bounds(path: Path) -> tuple[list[float], list[float]] | None:
    """(x range, y range) the scene view opens on, in world coordinates (y up), if set."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    scene_view = None
    bounds: dict[str, dict] = {}
    for c in reader.stream(store=store):
        batch = c.to_record_batch()
        names = batch.schema.names
        if "ViewBlueprint:display_name" in names and batch.column(
            "ViewBlueprint:display_name"
        ).to_pylist()[-1] == ["scene"]:
            scene_view = c.entity_path
        if "VisualBounds2D:range" in names:
            (value,) = batch.column("VisualBounds2D:range").to_pylist()[-1]
            bounds[c.entity_path.rsplit("/", 1)[0]] = value
    if scene_view not in bounds:
        return None
    b = bounds[scene_view]
    return b["x_range"], sorted(-y for y in b["y_range"])


def first_static(path: Path, entity: str, component: str):
    for c in RrdReader(path).stream():
        if c.entity_path.strip("/") == entity:
            batch = c.to_record_batch()
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[0]
    return None


@pytest.mark.slow
@pytest.mark.parametrize("scenario", every_scenario())
def test_every_scenario_blueprint_shows_data_in_readable_views(
    scenario: Path, tmp_path: Path, tiny_run
):
    out = tiny_run(scenario)  # the shared run of tests/tools/test_run.py's contract test
    rrd = out.run_dir / "recording.rrd"
    views, data = check_blueprint(rrd)
    # `cosim replay` builds the same blueprint from the MCAP alone
    replayed = tmp_path / "replayed.rrd"
    replay_to_rerun(out.run_dir / "recording.mcap", replayed, "replayed")
    again, _ = check_blueprint(replayed)
    assert sorted((v.kind, v.name, v.origin, v.queries, v.tab) for v in again) == sorted(
        (v.kind, v.name, v.origin, v.queries, v.tab) for v in views
    )
    kinds = {v.kind for v in views}
    assert {"2D", "StateTimeline", "TimeSeries", "TextLog"} <= kinds
    scene = next(v for v in views if v.name == "scene")
    assert scene.tab.startswith("simulation")
    charts = [v for v in views if v.tab.startswith("optimisation")]
    if scenario.stem.startswith("grasp"):
        assert any(v.name.startswith("Pareto front") for v in charts)
        # fingers drawn over the candidate points, and larger than them
        order = {
            e: first_static(rrd, f"world/{e}/spheres", "Points2D:draw_order")[0]
            for e in ("candidates", "fingers")
        }
        assert order["fingers"] > order["candidates"]
        radius = {e: first_static(rrd, f"world/{e}/spheres", "Points2D:radii")[0] for e in order}
        assert radius["fingers"] > 3 * radius["candidates"]
        # the solution index is a lane, never a line
        assert "StateChange:state" in data["grasp/state/solution"].components
        assert "Scalars:scalars" not in data["grasp/state/solution"].components
    elif scene.kind == "3D":  # the rover, the biped: a 3D scene, no 2D bounds
        assert scene_bounds(rrd) is None
    else:
        # the view opens on the action, not on the 10 x 10 m arena; the goal is in it
        (x0, x1), (y0, y1) = scene_bounds(rrd)
        config = load_scenario(scenario)
        assert max(x1 - x0, y1 - y0) < 0.8 * min(config.arena.width, config.arena.height)
        if getattr(config, "goal", None) is not None:
            gx, gy = config.goal.position
            assert x0 < gx < x1 and y0 < gy < y1
    if scenario.stem in ("push_to_goal", "capture_and_push"):
        lanes = [v for v in views if v.kind == "StateTimeline"]  # the solution's, the phase's
        active = [q for v in lanes for q in v.queries if q.endswith("/active")]
        assert len(active) >= 3  # one lane per robot, however many the placement chose


def test_synthetic_stream_blueprint(tmp_path: Path):
    """A stream without a views frame: generic plots of at most a dozen series each."""
    frames = [*synthetic.run(60, 5)]
    wide = Frame("/rover/state", "cosim.State", 7, {"v": list(range(16)), "w": 1.0})
    path = _write(tmp_path / "s.rrd", [*frames, wide])
    views, _ = check_blueprint(path)
    names = {v.name for v in views}
    assert {"grasp/state/q", "grasp/state/contact"} <= names
    assert {"rover/state/v (1/2)", "rover/state/v (2/2)", "rover/state/w"} <= names
    assert "grasp/state/t" not in names  # it repeats sim_time: a straight line


def _write(path: Path, frames) -> Path:
    with RerunSink(path, recording_id="bp") as sink:
        for frame in frames:
            sink.write(frame)
    return path


def _robots_state(i: int) -> Frame:
    t = 50_000_000 * i
    robots = [
        {"id": f"r{k}", "active": (i + k) % 4 < 2, "gap": 0.01 * k + 0.001 * i} for k in range(3)
    ]
    phase = "approach" if i < 10 else "push"
    return Frame("/swarm/state", "cosim.State", t, {"phase": phase, "robots": robots, "t": t / 1e9})


def test_single_level_wildcards_lanes_and_series_names(tmp_path: Path):
    """`robots/*/active` (Rerun filters have no single-level `*`) becomes explicit paths; on/off
    leaves and strings become state lanes with the kind's labels, not lines."""
    views = Views(
        plots=(
            Plot(
                "robots pushing",
                (
                    Series("swarm/state/phase", "phase"),
                    Series("swarm/state/robots/*/active", "r{0}"),
                ),
                states=(
                    State("true", "{name} pushing", (255, 200, 0)),
                    State("false", "{name} idle"),
                ),
            ),
            Plot("gap [m]", (Series("swarm/state/robots/*/gap", "robot r{0}"),)),
        )
    )
    frames = [Frame("/views", "cosim.Views", 0, views.to_json())]
    frames += [_robots_state(i) for i in range(20)]
    path = _write(tmp_path / "w.rrd", frames)
    found, data = check_blueprint(path)
    lanes = next(v for v in found if v.kind == "StateTimeline")
    assert lanes.queries == [
        "$origin/phase",
        "$origin/robots/0/active",
        "$origin/robots/1/active",
        "$origin/robots/2/active",
    ]
    gap = next(v for v in found if v.name == "gap [m]")
    assert gap.queries == ["$origin/0/gap", "$origin/1/gap", "$origin/2/gap"]
    assert "Scalars:scalars" not in data["swarm/state/robots/0/active"].components
    assert "Scalars:scalars" in data["swarm/state/robots/0/gap"].components
    assert not any("swarm/state/t" in set().union(*shown(v, data).values()) for v in found)
    styles = _static(path)
    assert styles["swarm/state/robots/1/gap"]["SeriesLines:names"] == ["robot r1"]
    config = styles["swarm/state/robots/2/active"]
    labels = dict(
        zip(config["StateConfiguration:values"], config["StateConfiguration:labels"], strict=True)
    )
    assert labels == {"false": "r2 idle", "true": "r2 pushing"}
    # a lane row only where the state changes: robot 0 is active on i % 4 in (0, 1)
    changes = _rows(path, "swarm/state/robots/0/active", "StateChange:state")
    assert [v for (v,) in changes] == ["true", "false"] * 5
    phases = _rows(path, "swarm/state/phase", "StateChange:state")
    assert [v for (v,) in phases] == ["approach", "push"]


def _static(path: Path) -> dict[str, dict[str, list]]:
    out: dict[str, dict[str, list]] = {}
    for c in RrdReader(path).stream():
        if c.is_static:
            batch = c.to_record_batch()
            for name in batch.schema.names:
                if ":" in name:
                    out.setdefault(c.entity_path.strip("/"), {})[name] = batch.column(
                        name
                    ).to_pylist()[-1]
    return out


def _rows(path: Path, entity: str, component: str) -> list:
    rows = []
    for c in RrdReader(path).stream():
        if c.entity_path.strip("/") == entity and not c.is_static:
            batch = c.to_record_batch()
            if component in batch.schema.names:
                times = batch.column(c.timeline_names[0]).to_pylist()
                rows += zip(times, batch.column(component).to_pylist(), strict=True)
    return [v for _, v in sorted(rows, key=lambda r: r[0])]


def test_a_plot_of_more_than_four_series_is_split(tmp_path: Path):
    """Six wheels: two plots of three, each legend whole (a plot tall enough for it)."""
    views = Views(plots=(Plot("wheel speeds [rad/s]", ("x/state/w/*",)),))
    frames = [Frame("/views", "cosim.Views", 0, views.to_json())]
    frames += [Frame("/x/state", "cosim.State", 1000 * i, {"w": [float(i)] * 6}) for i in range(5)]
    found, _ = check_blueprint(_write(tmp_path / "x.rrd", frames))
    assert sorted(v.name for v in found if v.kind == "TimeSeries") == [
        "wheel speeds [rad/s] (1/2)",
        "wheel speeds [rad/s] (2/2)",
    ]


def _solutions(stage: str, points: list[tuple[float, float]], g: int = 9) -> Frame:
    sols = [{"objectives": {"force": a, "effort": b}, "feasible": True} for a, b in points]
    return Frame("/optim/solutions", "cosim.Solutions", g, {"stage": stage, "solutions": sols})


def test_pareto_chart_axes_stages_and_the_exact_front(tmp_path: Path):
    """Objectives of different sizes each fill the box, with names and units on the axes; the
    refined picks are labelled with their result.json index, an exact front stands apart."""
    axes = (
        Axis.of(Objective("force", "min", "rad", "contact angle")),
        Axis.of(Objective("effort", "max", "m", "effort")),
    )
    views = Views(objectives=axes, pareto=(("force", "effort"),))
    frames = [Frame("/views", "cosim.Views", 0, views.to_json())]
    frames += [synthetic.generation(g) for g in range(10)]
    ga = [(x / 10, (1 - x / 10) ** 2 + 0.1) for x in range(11)]
    frames += [_solutions("ga", ga), _solutions("refined", [(0.25, 0.5), (0.75, 0.2)])]
    frames.append(_solutions("exact", [(x / 20, (1 - x / 20) ** 2) for x in range(21)]))
    path = _write(tmp_path / "p.rrd", frames)
    found, data = check_blueprint(path)
    (pareto,) = [v for v in found if v.name.startswith("Pareto")]
    assert pareto.name == "Pareto front: effort vs contact angle"
    chart = "optim/pareto/force-effort/chart"
    static = _static(path)
    titles = static[f"{chart}/titles"]["Points2D:labels"]
    assert titles == ["contact angle [deg] (min) →", "↑ effort [m] (max)"]
    assert static[f"{chart}/refined"]["Points2D:labels"] == ["#11", "#12"]  # after 11 GA ones
    exact = static[f"{chart}/exact"]
    assert len(exact["Points2D:positions"]) == 21
    assert exact["Points2D:colors"] != static[f"{chart}/refined"]["Points2D:colors"]
    legend = static[f"{chart}/legend"]["Points2D:labels"]
    assert "exact Pareto set" in legend and "refined, not simulated" in legend
    # degrees on x (0..57.3 deg) and metres on y, each mapped onto the box
    every_x = [math.degrees(x) for x, _ in ga] + [math.degrees(0.25), math.degrees(0.75)]
    every_y = [y for _, y in ga] + [0.5, 0.2] + [(1 - x / 20) ** 2 for x in range(21)]
    for g in range(10):
        front = np.asarray(synthetic.generation(g).data["front"])
        every_x += list(np.degrees(front[:, 0]))
        every_y += list(front[:, 1])
    frame = rerun_chart.chart_frame(np.array(every_x), np.array(every_y), 1.6, px=480.0)
    refined = np.asarray(static[f"{chart}/refined"]["Points2D:positions"])
    expected = frame.place(np.array([[math.degrees(0.25), 0.5], [math.degrees(0.75), 0.2]]))
    assert np.allclose(refined, expected)
    assert np.all((refined >= 0) & (refined <= [1.6, 1.0]))
    fronts = _rows(path, f"{chart}/front", "Points2D:positions")
    assert len(fronts) == 10  # one row per generation: scrub the generation timeline
    assert "generation" in data[f"{chart}/front"].timelines


def _growing(g: int) -> Frame:
    """A front that reaches further every generation: the chart limits change as it runs."""
    front = [[(1 + g) * x / 10, (1 + g) * (1 - x / 10) ** 2] for x in range(11)]
    data = {"generation": g, "n_evals": 10 * g, "objectives": ["force", "effort"]}
    data |= {"front": front, "best": {"force": 0.0, "effort": 0.0}, "hypervolume": float(g)}
    return Frame("/optim/generation", "cosim.Generation", g, data)


def _last_rows(path: Path, entity: str, component: str) -> dict[int, list]:
    """time -> the row logged last at that time (what the viewer shows there)."""
    out: dict[int, list] = {}
    for c in RrdReader(path).stream():
        if c.entity_path.strip("/") == entity and not c.is_static:
            batch = c.to_record_batch()
            for t, v in zip(
                batch.column(c.timeline_names[0]).to_pylist(),
                batch.column(component).to_pylist(),
                strict=True,
            ):
                out[t] = v
    return out


def test_a_live_view_flushed_as_it_goes_ends_with_the_same_charts(tmp_path: Path):
    """Flushed every generation (a live viewer), the limits grow and everything drawn before
    is drawn again in the new limits: the end is the same as one write at close."""
    frames = [_growing(g) for g in range(8)]
    once = _write(tmp_path / "once.rrd", frames)
    live = tmp_path / "live.rrd"
    with RerunSink(live, recording_id="bp") as sink:
        for frame in frames:
            sink.write(frame)
            sink.flush()
    for entity, component in [
        ("optim/pareto/force-effort/chart/front", "Points2D:positions"),
        ("optim/convergence/hypervolume/chart/cursor", "LineStrips2D:strips"),
    ]:
        a, b = _last_rows(once, entity, component), _last_rows(live, entity, component)
        assert a.keys() == b.keys() == set(range(8))
        for g in a:
            assert np.allclose(np.asarray(a[g], float), np.asarray(b[g], float)), (entity, g)
    assert (
        _static(once)["optim/pareto/force-effort/chart/ticks"]
        == _static(live)["optim/pareto/force-effort/chart/ticks"]
    )
