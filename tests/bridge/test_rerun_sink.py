import math

import numpy as np
import pytest
from rerun.chunk import RrdReader

from bridge import rerun_chart, rerun_map
from bridge.rerun_sink import RerunSink
from sim.core import foxglove as fg
from sim.core.frames import Frame
from tools import synthetic


def write(path, frames, **kwargs):
    with RerunSink(path, recording_id="test-run", **kwargs) as sink:
        for frame in frames:
            sink.write(frame)
    return path


def chunks(path):
    """entity path -> (timelines, rows on a timeline, static?) over every chunk of the
    recording (a static row is a style or a picture that holds on every timeline)."""
    out: dict[str, tuple[set[str], int, bool]] = {}
    for c in RrdReader(path).stream():
        timelines, rows, static = out.get(c.entity_path, (set(), 0, False))
        out[c.entity_path] = (
            timelines | set(c.timeline_names),
            rows + (0 if c.is_static else c.num_rows),
            static or c.is_static,
        )
    return out


def column(path, entity, component):
    """Every value of `component` (e.g. 'Arrows2D:vectors') logged at `entity`, in time order."""
    rows = []
    for c in RrdReader(path).stream():
        if c.entity_path != entity or c.is_static:
            continue
        batch = c.to_record_batch()
        if component in batch.schema.names:
            index = batch.column(c.timeline_names[0]).to_pylist()
            values = batch.column(component).to_pylist()
            rows.extend(zip(index, values, strict=True))
    return [v for _, v in sorted(rows, key=lambda r: r[0])]


def test_entity_paths_and_timelines(tmp_path):
    log = Frame("/log", "foxglove.Log", 5, fg.log(5, "hi"))
    frames = [*synthetic.run(100, 10), log, synthetic.generation(10)]  # sim_time, then generation
    path = write(tmp_path / "run.rrd", frames)
    reader = RrdReader(path)
    (recording,) = reader.recordings()
    assert (recording.application_id, recording.recording_id) == ("cosim", "test-run")
    assert len(reader.blueprints()) == 1
    found = chunks(path)
    for entity in [
        "/world/object/lines",
        "/world/fingers/spheres",
        "/world/fingers/arrows",
        "/grasp/state/t",
        "/grasp/state/q/2",
        "/grasp/state/contact/active",
        "/log",
    ]:
        assert found[entity][0] == {"sim_time"}, entity
    front = "/optim/pareto/force-effort/chart/front"
    for entity in [front, "/optim/objectives/force", "/optim/objectives/effort"]:
        assert found[entity][0] == {"generation"}, entity
    assert found["/optim/objectives/effort"][1] == 11
    assert found["/grasp/state/t"][1] == 100
    assert found["/world/fingers/arrows"][1] == 100
    assert found["/world/object/lines"][1] == 1  # unchanged rows are not repeated
    # static: the y-up world and the final front (shown on every timeline)
    assert found["/world"][2] and found["/optim/pareto/force-effort/chart/final"][2]
    assert "/grasp/state/phase" not in found  # strings skipped
    assert not any("log_time" in timelines for timelines, _, _ in found.values())


def test_scene_values(tmp_path):
    yaw = 0.5
    red = fg.color(1, 0, 0)
    entity = fg.entity(
        "e",
        0,
        lines=[fg.line([(0, 0), (1, 0), (1, 1)], rgba=red, thickness=0.02, kind=fg.LINE_LOOP)],
        arrows=[fg.arrow((1.0, 2.0), (0.3 * math.cos(yaw), 0.3 * math.sin(yaw)), rgba=red)],
        spheres=[fg.sphere((0.5, -0.5), 0.04, rgba=red)],
        texts=[fg.text((0, 1), "tip", rgba=red)],
        cubes=[fg.cube((0, 0), (2, 1), rgba=red, yaw=math.pi / 2)],
    )
    frames = [Frame("/scene", "foxglove.SceneUpdate", 1_000_000_000, fg.scene_update([entity]))]
    frames.append(
        Frame("/scene", "foxglove.SceneUpdate", 2_000_000_000, fg.scene_update([], ["e"], 2))
    )
    path = write(tmp_path / "scene.rrd", frames)
    (strips, _) = column(path, "/world/e/lines", "LineStrips2D:strips")
    assert np.allclose(strips[0], [[0, 0], [1, 0], [1, 1], [0, 0]])  # loop closed
    assert column(path, "/world/e/lines", "LineStrips2D:radii")[0] == pytest.approx([0.01])
    assert column(path, "/world/e/lines", "LineStrips2D:colors")[0] == [0xFF0000FF]
    (vectors, deleted) = column(path, "/world/e/arrows", "Arrows2D:vectors")
    assert np.allclose(vectors, [[0.3 * math.cos(yaw), 0.3 * math.sin(yaw)]])
    assert deleted == []  # entity deletion: an empty row
    assert np.allclose(column(path, "/world/e/arrows", "Arrows2D:origins")[0], [[1, 2]])
    assert np.allclose(column(path, "/world/e/spheres", "Points2D:positions")[0], [[0.5, -0.5]])
    assert column(path, "/world/e/spheres", "Points2D:radii")[0] == pytest.approx([0.04])
    assert column(path, "/world/e/texts", "Points2D:labels")[0] == ["tip"]
    (rect, _) = column(path, "/world/e/cubes", "LineStrips2D:strips")
    assert np.allclose(np.abs(rect[0]), [[0.5, 1]] * 5, atol=1e-9)  # rotated 90 degrees


def test_generation_and_generic_values(tmp_path):
    state = Frame(
        "/rover/state",
        "cosim.State",
        3_000_000,
        {"ok": True, "pose": {"x": 1, "y": 2.5}, "path": list(range(17)), "v": [[1, 2]]},
    )
    path = write(tmp_path / "g.rrd", [synthetic.generation(0), synthetic.generation(1), state])
    assert column(path, "/optim/objectives/effort", "Scalars:scalars") == [[1.0], [0.5]]
    # each generation's front in the chart box, x and y each scaled onto it
    pareto = column(path, "/optim/pareto/force-effort/chart/front", "Points2D:positions")
    fronts = [np.asarray(synthetic.generation(g).data["front"]) for g in (0, 1)]
    every = np.vstack(fronts)
    frame = rerun_chart.chart_frame(every[:, 0], every[:, 1], 1.6, px=480.0)
    assert np.allclose(pareto[1], frame.place(fronts[1]))
    found = chunks(path)
    assert column(path, "/rover/state/ok", "Scalars:scalars") == [[1.0]]
    assert column(path, "/rover/state/pose/y", "Scalars:scalars") == [[2.5]]
    assert column(path, "/rover/state/v/0/1", "Scalars:scalars") == [[2.0]]
    assert not any(p.startswith("/rover/state/path") for p in found)  # > 16 elements


def test_batches_are_flushed_when_many_rows_wait(tmp_path):
    path = write(tmp_path / "b.rrd", [synthetic.state(i) for i in range(50)], max_pending=40)
    assert chunks(path)["/grasp/state/t"][1] == 50


def test_rerun_map_geometry():
    q = fg.pose((0, 0), math.pi / 2)["orientation"]
    assert np.allclose(rerun_map.rotate(q, (1, 0, 0)), (0, 1, 0))
    segs = fg.line([(0, 0), (1, 0), (2, 0), (3, 0)], rgba=fg.color(0, 0, 0), kind=fg.LINE_LIST)
    strips, _, _ = rerun_map.line_strips([segs])
    assert [s.tolist() for s in strips] == [[[0, 0], [1, 0]], [[2, 0], [3, 0]]]
    posed = {**segs, "pose": fg.pose((1, 1), math.pi), "type": fg.LINE_STRIP}
    (strip,), _, radii = rerun_map.line_strips([{**posed, "scale_invariant": True}])
    assert np.allclose(strip[1], [0, 1]) and radii == [-0.0025]  # negative: UI points
    leaves = dict(rerun_map.numeric_leaves({"a": {"b": [1, False]}, "s": "x", "timestamp": 4}))
    assert leaves == {"a/b/0": 1.0, "a/b/1": 0.0}


def test_blueprint_shows_scene_objectives_pareto_and_state(tmp_path):
    path = write(tmp_path / "bp.rrd", synthetic.run(20, 3))
    reader = RrdReader(path)
    views, timeline = {}, None
    for c in reader.stream(store=reader.blueprints()[0]):
        batch = c.to_record_batch()
        names = batch.schema.names
        if "ViewBlueprint:display_name" in names:
            (name,) = batch.column("ViewBlueprint:display_name").to_pylist()[-1]
            (kind,) = batch.column("ViewBlueprint:class_identifier").to_pylist()[-1]
            (origin,) = batch.column("ViewBlueprint:space_origin").to_pylist()[-1]
            views[name] = (kind, origin)
        if "TimePanelBlueprint:timeline" in names:
            (timeline,) = batch.column("TimePanelBlueprint:timeline").to_pylist()[-1]
    assert views == {
        "scene": ("2D", "/"),
        "Pareto front: effort vs force": ("2D", "optim/pareto/force-effort"),
        "best force (min) by generation": ("2D", "optim/convergence/force"),
        "best effort (min) by generation": ("2D", "optim/convergence/effort"),
        "grasp/state/q": ("TimeSeries", "grasp/state/q"),
        "grasp/state/contact": ("TimeSeries", "grasp/state/contact"),
    }
    assert timeline == "sim_time"
