"""3D scenes: the Foxglove builders make messages that fit Foxglove's own JSON Schemas, and
the Rerun sink turns them into 3D archetypes (read back with the official reader)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rerun.chunk import RrdReader

from bridge import schemas
from bridge.rerun_sink import RerunSink
from sim.core import foxglove as fg
from sim.core.frames import Frame
from sim.core.kind import Views
from sim.core.transforms import quat_from_rpy, quat_rotate

RED, GREY = fg.color(1, 0, 0), fg.color(0.5, 0.5, 0.5)
Q = quat_from_rpy(0.1, -0.2, 0.7)
GRID = np.array([[x, y, 0.1 * x * y] for y in range(3) for x in range(3)], float)
TRIS = [0, 1, 4, 0, 4, 3, 1, 2, 5, 1, 5, 4]  # two squares of a 3 x 3 heightmap


def scene_3d(t_ns: int = 0) -> list[Frame]:
    terrain = fg.entity(
        "terrain", t_ns, triangles=[fg.triangles(GRID, TRIS, rgba=GREY, colors=[RED] * len(GRID))]
    )
    body = fg.entity(
        "chassis",
        t_ns,
        frame_id="base",
        cubes=[fg.cube((0, 0, 0.1), (0.6, 0.4, 0.2), rgba=RED, orientation=Q)],
        spheres=[fg.sphere((0.3, 0.2, -0.1), 0.05, rgba=RED)],
        cylinders=[fg.cylinder((0.3, -0.2, -0.1), 0.1, 0.05, rgba=RED, orientation=Q)],
        lines=[fg.line([(0, 0, 0), (1, 0, 0.5), (1, 1, 1)], rgba=RED)],
        arrows=[fg.arrow((0, 0, 0), (0.0, 0.0, 2.0), rgba=RED)],
    )
    tf = fg.frame_transforms([fg.frame_transform(t_ns, "world", "base", (1.0, 2.0, 0.5), Q)])
    return [
        Frame("/views", "cosim.Views", 0, Views(scene="3d").to_json()),
        Frame("/tf", "foxglove.FrameTransforms", t_ns, tf),
        Frame("/scene", "foxglove.SceneUpdate", t_ns, fg.scene_update([terrain, body])),
    ]


def test_3d_messages_fit_the_official_foxglove_schemas():
    _views, tf, scene = scene_3d(5)
    assert schemas.errors("foxglove.SceneUpdate", scene.data) == []
    assert schemas.errors("foxglove.FrameTransforms", tf.data) == []
    (_, body) = scene.data["entities"]
    arrow = body["arrows"][0]
    # the arrow points along +z: its pose turns +x onto +z, its length is |direction|
    q = arrow["pose"]["orientation"]
    assert np.allclose(quat_rotate((q["x"], q["y"], q["z"], q["w"]), (1, 0, 0)), (0, 0, 1))
    assert arrow["shaft_length"] + arrow["head_length"] == pytest.approx(2.0)
    # a misspelt or missing field is caught by the official schema
    broken = dict(body["cylinders"][0])
    del broken["bottom_scale"]
    bad = fg.scene_update([fg.entity("x", 0, cylinders=[broken])])
    assert any("bottom_scale" in e for e in schemas.errors("foxglove.SceneUpdate", bad))


def components(path) -> dict[str, dict[str, list]]:
    """entity path -> component name -> values of the non-static rows."""
    out: dict[str, dict[str, list]] = {}
    for c in RrdReader(path).stream():
        batch = c.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                out.setdefault(c.entity_path, {}).setdefault(name, []).extend(
                    batch.column(name).to_pylist()
                )
    return out


def test_rerun_draws_3d_archetypes_and_follows_the_frame(tmp_path):
    path = tmp_path / "3d.rrd"
    with RerunSink(path, recording_id="three-d") as sink:
        for frame in scene_3d(1_000_000):
            sink.write(frame)
    found = components(path)
    body = "/world/base/chassis"  # the entity lives in frame `base`, below its transform
    boxes = found[f"{body}/cubes"]
    assert np.allclose(boxes["Boxes3D:half_sizes"][0], [[0.3, 0.2, 0.1]])
    assert np.allclose(boxes["Boxes3D:quaternions"][0], [Q])
    assert np.allclose(found[f"{body}/spheres"]["Ellipsoids3D:centers"][0], [[0.3, 0.2, -0.1]])
    cyl = found[f"{body}/cylinders"]
    assert cyl["Cylinders3D:lengths"][0] == pytest.approx([0.05])
    assert cyl["Cylinders3D:radii"][0] == pytest.approx([0.1])
    (strip,) = found[f"{body}/lines"]["LineStrips3D:strips"][0]
    assert np.allclose(strip, [[0, 0, 0], [1, 0, 0.5], [1, 1, 1]])
    assert np.allclose(found[f"{body}/arrows"]["Arrows3D:vectors"][0], [[0, 0, 2]], atol=1e-12)
    mesh = found["/world/terrain/triangles"]
    assert np.allclose(mesh["Mesh3D:vertex_positions"][0], GRID)
    assert np.asarray(mesh["Mesh3D:triangle_indices"][0]).reshape(-1).tolist() == TRIS
    tf = found["/world/base"]
    assert np.allclose(tf["Transform3D:translation"][0], [1.0, 2.0, 0.5])
    assert np.allclose(tf["Transform3D:quaternion"][0], Q)
    assert "/world" not in found or "Transform3D:scale" not in found["/world"]  # no y flip


def test_planar_scenes_stay_2d(tmp_path):
    path = tmp_path / "2d.rrd"
    ent = fg.entity("e", 0, spheres=[fg.sphere((0.5, -0.5), 0.04, rgba=RED)])
    with RerunSink(path, recording_id="two-d") as sink:
        sink.write(Frame("/views", "cosim.Views", 0, Views().to_json()))
        sink.write(Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update([ent])))
    found = components(path)
    assert np.allclose(found["/world/e/spheres"]["Points2D:positions"][0], [[0.5, -0.5]])
    assert found["/world"]["Transform3D:scale"] == [[[1.0, -1.0, 1.0]]]  # drawn y up
    assert math.isclose(found["/world/e/spheres"]["Points2D:radii"][0][0], 0.04, rel_tol=1e-6)
