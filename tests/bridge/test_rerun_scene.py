"""The Rerun scene a reviewer opens: the 3D eye behind the robot and following it, entities a
kind hides, the marker legend, stairs with their heights, and trails of moving robots. Each
recording is written by the real sink and read back with Rerun's own reader."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from bridge.rerun_sink import RerunSink
from sim.core import foxglove as fg
from sim.core.frames import Frame
from sim.core.kind import Camera, Views
from sim.core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
RED = fg.color(1, 0, 0)
S = 1_000_000_000  # ns per s


def _write(path: Path, frames: list[Frame]) -> Path:
    with RerunSink(path, recording_id="scene") as sink:
        for frame in frames:
            sink.write(frame)
    return path


def _views(views: Views) -> Frame:
    return Frame("/views", "cosim.Views", 0, views.to_json())


def _blueprint(path: Path) -> dict[str, dict[str, list]]:
    """Last value of every blueprint component, by blueprint entity path."""
    reader = RrdReader(path)
    (store,) = reader.blueprints()
    last: dict[str, dict[str, list]] = {}
    for c in reader.stream(store=store):
        batch = c.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                last.setdefault(c.entity_path.strip("/"), {})[name] = batch.column(
                    name
                ).to_pylist()[-1]
    return last


def _eye(path: Path) -> dict[str, list]:
    (eye,) = [v for k, v in _blueprint(path).items() if k.endswith("/EyeControls3D")]
    return eye


def _entities(path: Path) -> dict[str, set[str]]:
    """Recording entity path -> its components."""
    out: dict[str, set[str]] = {}
    for c in RrdReader(path).stream():
        out.setdefault(c.entity_path.strip("/"), set()).update(c.to_record_batch().schema.names)
    return out


def _driving(n: int = 11) -> list[Frame]:
    """A body in frame `base` driven from (2, 1, 0.5) to (2, 11, 0.5) along +y over 10 s."""
    frames = []
    for i in range(n):
        t = i * S
        xyz = (2.0, 1.0 + i, 0.5)
        tf = fg.frame_transforms([fg.frame_transform(t, "world", "base", xyz, (0, 0, 0, 1))])
        body = fg.entity(
            "body", t, frame_id="base", cubes=[fg.cube((0, 0, 0), (1, 0.6, 0.4), rgba=RED)]
        )
        frames += [
            Frame("/tf", "foxglove.FrameTransforms", t, tf),
            Frame("/scene", "foxglove.SceneUpdate", t, fg.scene_update([body])),
        ]
    return frames


def test_the_eye_sits_behind_the_robot_and_tracks_it(tmp_path: Path):
    camera = Camera("body", span=6.0, azimuth=0.0, elevation=30.0)
    rrd = _write(tmp_path / "a.rrd", [_views(Views(scene="3d", camera=camera)), *_driving()])
    eye = _eye(rrd)
    # the eye follows the body's own entity (one that has data), not the whole scene
    (target,) = eye["EyeControls3D:tracking_entity"]
    assert target == "world/base/body/cubes"
    assert "Boxes3D:centers" in _entities(rrd)[target]
    # it looks at where the body starts (its frame's first translation: the cube is at its
    # frame's origin) ...
    (look,) = eye["EyeControls3D:look_target"]
    assert look == pytest.approx([2.0, 1.0, 0.5], abs=1e-5)
    # ... from behind its motion (+y: so from -y), 30 deg up, at the distance where 6 m fill
    # the 55 deg field of view's height: 3 / tan(27.5 deg) = 5.763 m
    (pos,) = eye["EyeControls3D:position"]
    d = 3.0 / math.tan(math.radians(27.5))
    expected = [2.0, 1.0 - d * math.cos(math.radians(30)), 0.5 + d * math.sin(math.radians(30))]
    assert pos == pytest.approx(expected, abs=1e-4)
    assert eye["EyeControls3D:eye_up"] == [[0.0, 0.0, 1.0]]


def test_the_azimuth_turns_the_eye_to_the_robots_left(tmp_path: Path):
    camera = Camera("body", span=6.0, azimuth=90.0, elevation=0.0)
    rrd = _write(tmp_path / "a.rrd", [_views(Views(scene="3d", camera=camera)), *_driving()])
    (pos,) = _eye(rrd)["EyeControls3D:position"]
    # heading +y: its left is -x; level with the body
    d = 3.0 / math.tan(math.radians(27.5))
    assert pos == pytest.approx([2.0 - d, 1.0, 0.5], abs=1e-4)


def test_no_camera_keeps_rerun_s_default_eye(tmp_path: Path):
    rrd = _write(tmp_path / "a.rrd", [_views(Views(scene="3d")), *_driving()])
    assert not [k for k in _blueprint(rrd) if k.endswith("/EyeControls3D")]


def test_hidden_entities_start_hidden_and_the_legend_is_a_panel(tmp_path: Path):
    legend = (("red sphere", "the centre of mass"), ("blue line", "the path"))
    views = Views(scene="3d", hidden=("map",), legend=legend)
    ball = fg.entity("ball", 0, spheres=[fg.sphere((0, 0, 0), 0.1, rgba=RED)])
    chart = fg.entity("map", 0, spheres=[fg.sphere((5, 0, 0), 0.1, rgba=RED)])
    log = Frame("/log", "foxglove.Log", S, fg.log(S, "walked"))
    frames = [
        _views(views),
        Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update([ball, chart])),
        log,
    ]
    rrd = _write(tmp_path / "a.rrd", frames)
    bp = _blueprint(rrd)
    hidden = {k: v for k, v in bp.items() if v.get("EntityBehavior:visible") == [False]}
    (key,) = hidden  # an override of the scene view's contents, on the hidden entity
    assert "/ViewContents/overrides/world/map/" in key
    # the legend's text, static, shown by a text view in the simulation tab
    docs = [
        c.to_record_batch().column("TextDocument:text").to_pylist()[0]
        for c in RrdReader(rrd).stream()
        if c.entity_path.strip("/") == "legend" and c.is_static
    ]
    assert docs and "**red sphere**: the centre of mass" in docs[0][0]
    assert "**blue line**: the path" in docs[0][0]
    classes = [v.get("ViewBlueprint:class_identifier") for v in bp.values()]
    assert ["TextDocument"] in classes


def test_stairs_are_drawn_with_their_heights_and_risers_shaded(tmp_path: Path):
    from sim.core import registry

    config = load_scenario(ROOT / "scenarios" / "biped_stairs.yaml")
    kind = registry.kind_class(config.kind)(config)
    rrd = _write(tmp_path / "a.rrd", [_views(kind.views()), *kind.static_frames()])
    for c in RrdReader(rrd).stream():
        if c.entity_path.strip("/") == "world/ground/triangles":
            batch = c.to_record_batch()
            xyz = np.array(batch.column("Mesh3D:vertex_positions").to_pylist()[0], float)
            rgba = np.array(batch.column("Mesh3D:vertex_colors").to_pylist()[0], np.uint64).ravel()
    rise = config.terrain.height
    levels = np.unique(np.round(xyz[:, 2] / rise, 6))
    # every stair at its height: consecutive whole multiples of the rise, not a flat strip
    assert len(levels) >= config.verify.steps + 3
    assert np.allclose(levels, np.round(levels)) and np.all(np.diff(levels) == 1)
    # risers (the vertical quads) darker than any tread, treads in two shades
    shades = set(rgba.tolist())  # 0xRRGGBBAA
    assert len(shades) == 3
    riser = min(shades, key=lambda c: (c >> 24) & 0xFF)
    treads = shades - {riser}
    assert all(((t >> 24) & 0xFF) - ((riser >> 24) & 0xFF) > 40 for t in treads)
    edges = _entities(rrd).get("world/ground/lines", set())
    assert "LineStrips3D:strips" in edges  # each tread outlined


def test_the_rover_and_the_bipeds_name_a_body_to_follow_and_a_legend():
    from sim.core import registry

    for stem, follow in (("rover_hills", "body"), ("biped_flat", "skeleton")):
        config = load_scenario(ROOT / "scenarios" / f"{stem}.yaml")
        views = registry.kind_class(config.kind)(config).views()
        assert views.camera is not None and views.camera.follow == follow
        assert views.camera.span > 0 and len(views.legend) >= 4
    for stem in ("grasp_form_rectangle", "capture_and_push"):  # 2D scenes: a legend, no eye
        config = load_scenario(ROOT / "scenarios" / f"{stem}.yaml")
        views = registry.kind_class(config.kind)(config).views()
        assert views.camera is None and len(views.legend) >= 4


def _swarm_record(t: float) -> dict:
    """Two robots driving along +x at 0.2 and 0.1 m/s from x = 0, the object still."""
    robots = [
        {"id": f"r{i}", "pose": [v * t, float(i), 0.0], "wheel_speeds": [1.0, 1.0], "active": False}
        for i, v in enumerate((0.2, 0.1))
    ]
    return {"t": t, "object": {"pose": [3.0, 3.0, 0.0]}, "robots": robots, "obstacles": []}


def test_swarm_robots_leave_trails_from_where_they_started(tmp_path: Path):
    from sim.core import registry

    config = load_scenario(ROOT / "scenarios" / "capture_and_push.yaml")
    kind = registry.kind_class(config.kind)(config)
    records = [_swarm_record(0.05 * k) for k in range(41)]  # 2 s at 20 Hz
    frames = kind.scene_builder().frames(records, 0.0, 0)
    rrd = _write(tmp_path / "a.rrd", [_views(kind.views()), *frames])
    rows = []
    for c in RrdReader(rrd).stream():
        batch = c.to_record_batch()
        if c.entity_path.strip("/") == "world/trails/lines" and not c.is_static:
            rows += batch.column("LineStrips2D:strips").to_pylist()
    # redrawn every 0.5 s: at 0, 0.5, 1, 1.5 and 2 s; one strip per robot and the object
    assert len(rows) == 5
    last = rows[-1]
    assert len(last) == 3
    r0, r1 = (np.array(strip, float) for strip in last[:2])
    # from the start to where the robot is at 2 s (0.4 m and 0.2 m along x)
    assert r0[0] == pytest.approx([0.0, 0.0]) and r0[-1] == pytest.approx([0.4, 0.0])
    assert r1[0] == pytest.approx([0.0, 1.0]) and r1[-1] == pytest.approx([0.2, 1.0])
    # points about TRAIL_STEP (0.02 m) apart, not one per control step
    assert 15 <= len(r0) <= 22 and 8 <= len(r1) <= 12
    assert any("trail" in meaning for _, meaning in kind.views().legend)


@pytest.mark.slow
def test_a_rover_run_opens_on_the_rover_and_leaves_its_track(tiny_run):
    """The shared tiny rover run: the eye looks at the rover's start (on the ground there),
    tracks its chassis and the driven track is drawn."""
    out = tiny_run(ROOT / "scenarios" / "rover_hills.yaml")
    rrd = out.run_dir / "recording.rrd"
    eye = _eye(rrd)
    assert eye["EyeControls3D:tracking_entity"] == ["world/rover/body/cubes"]
    config = load_scenario(ROOT / "scenarios" / "rover_hills.yaml")
    (look,) = eye["EyeControls3D:look_target"]
    assert math.dist(look[:2], config.start) < 0.5  # the chassis' centre at the start
    (pos,) = eye["EyeControls3D:position"]
    # the view's height shows about 9 m: the eye within ~9 m of the rover, not the 32 m field
    assert 5.0 < math.dist(pos, look) < 12.0 and pos[2] > look[2]
    entities = _entities(rrd)
    assert "Boxes3D:centers" in entities["world/rover/body/cubes"]
    assert "LineStrips3D:strips" in entities["world/track/lines"]
