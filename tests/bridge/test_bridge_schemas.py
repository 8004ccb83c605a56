import copy
import json
from pathlib import Path

import jsonschema
import pytest

import bridge
from bridge import schemas
from sim.core import foxglove as fg
from tools import synthetic

SCHEMA_DIR = Path(bridge.__file__).parent / "schemas"


def scene_update() -> dict:
    """A SceneUpdate written by hand the way Foxglove documents it: strip, arrows, spheres."""
    white = {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}
    origin = {"x": 0.0, "y": 0.0, "z": 0.0}
    identity = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    pose = {"position": origin, "orientation": identity}
    entity = {
        "timestamp": {"sec": 1, "nsec": 500_000_000},
        "frame_id": "world",
        "id": "gripper",
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [{"key": "kind", "value": "grasp"}],
        "arrows": [
            {
                "pose": {"position": {"x": 0.1, "y": 0.2, "z": 0.0}, "orientation": identity},
                "shaft_length": 0.05,
                "shaft_diameter": 0.004,
                "head_length": 0.01,
                "head_diameter": 0.01,
                "color": white,
            }
        ],
        "cubes": [],
        "spheres": [
            {"pose": pose, "size": {"x": 0.01, "y": 0.01, "z": 0.01}, "color": white},
        ],
        "cylinders": [],
        "lines": [
            {
                "type": 0,
                "pose": pose,
                "thickness": 0.002,
                "scale_invariant": False,
                "points": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": 0.1, "y": 0.0, "z": 0.0}],
                "color": white,
                "colors": [],
                "indices": [],
            }
        ],
        "triangles": [],
        "texts": [],
        "models": [],
    }
    return {"deletions": [], "entities": [entity]}


@pytest.mark.parametrize("name", [*schemas.FOXGLOVE_SCHEMAS, "cosim.Generation"])
def test_schema_files_are_valid_json_schema_titled_by_name(name):
    value = schemas.schema(name)
    jsonschema.Draft202012Validator.check_schema(value)
    assert value["title"] == name
    assert schemas.schema_bytes(name) == (SCHEMA_DIR / f"{name}.json").read_bytes()


def test_foxglove_files_are_foxglove_generated_and_nest_the_primitives():
    for path in SCHEMA_DIR.glob("foxglove.*.json"):
        assert "foxglove-sdk" in json.loads(path.read_text())["$comment"], path.name
    entity = schemas.schema("foxglove.SceneUpdate")["properties"]["entities"]["items"]
    assert entity["title"] == "foxglove.SceneEntity"
    nested = {k: v["items"]["title"] for k, v in entity["properties"].items() if "items" in v}
    for kind, title in [
        ("arrows", "foxglove.ArrowPrimitive"),
        ("spheres", "foxglove.SpherePrimitive"),
        ("lines", "foxglove.LinePrimitive"),
        ("texts", "foxglove.TextPrimitive"),
        ("cubes", "foxglove.CubePrimitive"),
    ]:
        assert nested[kind] == title


def test_hand_written_scene_update_validates():
    schemas.validate("foxglove.SceneUpdate", scene_update())
    assert schemas.errors("foxglove.SceneUpdate", scene_update()) == []


@pytest.mark.parametrize(
    ("mutate", "where"),
    [
        (lambda m: m["entities"][0]["lines"][0].update(points=[[0.0, 0.0]]), "points/0"),
        (lambda m: m["entities"][0]["lines"][0].update(type=7), "type"),
        (lambda m: m["entities"][0]["arrows"][0].pop("color"), "arrows/0"),
        (lambda m: m["entities"][0]["spheres"][0]["size"].update(x="big"), "size/x"),
        (lambda m: m["entities"][0].update(timestamp={"sec": -1, "nsec": 0}), "timestamp/sec"),
        (lambda m: m["entities"][0].pop("id"), "entities/0"),
    ],
)
def test_malformed_scene_update_does_not_validate(mutate, where):
    message = copy.deepcopy(scene_update())
    mutate(message)
    with pytest.raises(jsonschema.ValidationError):
        schemas.validate("foxglove.SceneUpdate", message)
    assert any(where in e for e in schemas.errors("foxglove.SceneUpdate", message))


def test_builders_produce_valid_messages():
    entity = fg.entity(
        "all",
        1_234_567_890,
        lines=[fg.line([(0, 0), (1, 1)], rgba=synthetic.GREY, kind=fg.LINE_LIST)],
        arrows=[fg.arrow((0, 0), (0, 0.1), rgba=synthetic.RED)],
        spheres=[fg.sphere((0.5, 0.5), 0.01, rgba=synthetic.BLUE)],
        cubes=[fg.cube((0, 0), (0.2, 0.1), rgba=synthetic.GREY, yaw=0.3)],
        texts=[fg.text((0, 0), "hello", rgba=synthetic.GREY)],
        metadata={"k": "v"},
    )
    schemas.validate("foxglove.SceneEntity", entity)
    schemas.validate("foxglove.SceneUpdate", fg.scene_update([entity], ["old"], 5))
    schemas.validate("foxglove.Log", fg.log(3, "started", level="warning"))
    assert fg.time(1_234_567_890) == {"sec": 1, "nsec": 234_567_890}
    for frame in synthetic.run(3, 2):
        schemas.validate(frame.schema, frame.data)


def test_other_foxglove_messages():
    identity = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    tf = {
        "timestamp": {"sec": 0, "nsec": 0},
        "parent_frame_id": "world",
        "child_frame_id": "object",
        "translation": {"x": 1.0, "y": 0.0, "z": 0.0},
        "rotation": identity,
    }
    schemas.validate("foxglove.FrameTransforms", {"transforms": [tf]})
    poses = {"timestamp": {"sec": 0, "nsec": 0}, "frame_id": "world", "poses": [fg.pose((1, 2))]}
    schemas.validate("foxglove.PosesInFrame", poses)
    with pytest.raises(jsonschema.ValidationError):
        schemas.validate("foxglove.FrameTransforms", {"transforms": [{**tf, "rotation": None}]})
    with pytest.raises(jsonschema.ValidationError):
        schemas.validate("foxglove.Log", {**fg.log(0, "x"), "level": 9})


def test_project_schemas():
    assert json.loads(schemas.schema_bytes("cosim.State")) == {
        "title": "cosim.State",
        "type": "object",
    }
    schemas.validate("cosim.State", {"anything": [1, "two"]})
    with pytest.raises(jsonschema.ValidationError):
        schemas.validate("cosim.State", [1, 2])
    with pytest.raises(jsonschema.ValidationError):
        schemas.validate("cosim.Generation", {**synthetic.generation(0).data, "front": [["a"]]})
    with pytest.raises(KeyError):
        schemas.schema_bytes("foxglove.NoSuchThing")
