"""The cosim.* JSON Schemas: every one used on a topic names its fields (with units), a kind's
own lives in its package, and every frame of a real run fits its schema."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from mcap.reader import make_reader

from bridge import schemas
from bridge.mcap_read import read_frames
from sim.core import registry
from tests.conftest import every_scenario

ROOT = Path(__file__).resolve().parents[2]
PERMISSIVE = {"type": "object"}


def _schema_files() -> list[Path]:
    return sorted((ROOT / "bridge" / "schemas").glob("cosim.*.json")) + sorted(
        (ROOT / "sim" / "kinds").glob("*/schemas/cosim.*.json")
    )


def _names_in_frame_calls() -> set[str]:
    """Every `cosim.*` schema name a `Frame(...)` call of the project's code passes."""
    found = set()
    for folder in ("sim", "tools", "bridge"):
        for path in (ROOT / folder).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            found |= set(re.findall(r'Frame\([^()]*?"(cosim\.[A-Za-z]+)"', text, re.S))
    # tools.synthetic's test data (the plug-in fallback) and tools/bench/zenoh_sink's payload
    return found - {"cosim.State", "cosim.BenchState"}


def _leaves_without_description(value: Any, where: str) -> list[str]:
    """Properties (at any depth) whose schema has no description."""
    out = []
    if isinstance(value, dict):
        for key in ("properties", "patternProperties"):
            for name, sub in value.get(key, {}).items():
                if "description" not in sub:
                    out.append(f"{where}/{name}")
                out += _leaves_without_description(sub, f"{where}/{name}")
        for key in ("items", "additionalProperties"):
            if isinstance(value.get(key), dict):
                out += _leaves_without_description(value[key], f"{where}/{key}")
    return out


def test_every_cosim_schema_a_frame_names_has_a_file():
    names = _names_in_frame_calls()
    assert {"cosim.Solutions", "cosim.Quality", "cosim.GraspState", "cosim.RoverState"} <= names
    assert {"cosim.BipedState", "cosim.SwarmState", "cosim.SweepPoint"} <= names
    for name in sorted(names):
        assert not schemas.is_placeholder(name), name
        assert schemas.schema(name).get("properties"), name


@pytest.mark.parametrize("path", _schema_files(), ids=lambda p: p.stem)
def test_schema_files_are_json_schema_with_every_field_described(path: Path):
    value = json.loads(path.read_text())
    jsonschema.Draft202012Validator.check_schema(value)
    assert value["title"] == path.stem and value["description"]
    assert schemas.schema_bytes(path.stem) == path.read_bytes()
    assert _leaves_without_description(value, "") == []


def test_kind_schemas_are_package_data_of_the_kind():
    assert not list((ROOT / "bridge" / "schemas").glob("cosim.*State.json"))
    assert registry.package("biped_walk") == registry.package("biped") == "sim.kinds.biped"
    assert registry.package("push") == "sim.kinds.swarm"
    for kind, name in [
        ("grasp", "cosim.GraspState"),
        ("rover", "cosim.RoverState"),
        ("biped", "cosim.BipedState"),
        ("swarm_capture", "cosim.SwarmState"),
    ]:
        folder = ROOT / Path(*registry.package(kind).split(".")) / "schemas"
        assert schemas.schema_bytes(name) == (folder / f"{name}.json").read_bytes()


def test_a_name_without_a_file_keeps_the_permissive_schema():
    assert schemas.is_placeholder("cosim.ToyState")
    assert schemas.schema("cosim.ToyState") == {"title": "cosim.ToyState", **PERMISSIVE}
    schemas.validate("cosim.ToyState", {"anything": 1})


def test_a_wrong_field_type_is_refused():
    state = {
        "t": 0.5,
        "solution": 2,
        "pose": [0.001, 0.0, 0.01],
        "wrench": [1.0, 0.0, 0.0],
        "contact_forces": [[0.1, 0.2], [0.3, -0.1], [0.0, 0.0]],
        "displacement": 0.001,
        "rotation": 0.01,
    }
    assert schemas.errors("cosim.GraspState", state) == []
    for field, wrong in [("rotation", "0.01"), ("solution", 2.5), ("pose", [0.0, 0.0])]:
        assert schemas.errors("cosim.GraspState", state | {field: wrong}), field
    missing = {k: v for k, v in state.items() if k != "contact_forces"}
    assert schemas.errors("cosim.GraspState", missing)
    good = {"stage": "refined", "solutions": [{"objectives": {"f": 1.0}, "feasible": True}]}
    good["solutions"][0]["stage"] = "refined"
    assert schemas.errors("cosim.Solutions", good) == []
    bad = copy.deepcopy(good)
    bad["solutions"][0]["objectives"]["f"] = "1.0"
    assert schemas.errors("cosim.Solutions", bad)


def _wrong_type(value: Any) -> Any:
    return 12345 if isinstance(value, str) else "wrong"


@pytest.mark.slow
@pytest.mark.parametrize("path", every_scenario())
def test_every_frame_of_a_tiny_run_fits_its_schema(path: Path, tiny_run):
    mcap = tiny_run(path).run_dir / "recording.mcap"
    seen: dict[str, dict[str, Any]] = {}
    for frame in read_frames(mcap):
        assert schemas.errors(frame.schema, frame.data) == [], (frame.topic, frame.log_time_ns)
        seen.setdefault(frame.schema, frame.data)
    # the MCAP declares the files' schemas, none of them the placeholder
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    declared = {s.name: json.loads(s.data) for s in summary.schemas.values()}
    assert set(declared) == set(seen)
    for name, value in declared.items():
        assert value.get("properties"), name
    # one required field planted with a wrong type: the frame no longer fits
    for name, data in seen.items():
        if name.startswith("cosim."):
            field = schemas.schema(name)["required"][0]
            planted = copy.deepcopy(data) | {field: _wrong_type(data[field])}
            assert schemas.errors(name, planted), (name, field)
    assert any(n.endswith("State") for n in seen)


@pytest.mark.slow
def test_sweep_rows_fit_the_sweep_point_schema(tmp_path):
    from tools import sweep as sw

    points = sw.grid_points([sw.parse_grid("boundary_points=24,oops")])
    grasp = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
    quick = ["ga.population=8", "ga.generations=2", "refine.solutions=1", "verify.solutions=1"]
    plan = sw.plan_sweep(
        grasp, points, overrides=quick, out=tmp_path / "s", mcap=False, plots=False
    )
    rows = sw.run_sweep(plan)
    assert [r["status"] for r in rows] == ["ok", "invalid"]
    for row in rows:
        assert schemas.errors("cosim.SweepPoint", row) == [], row
    assert schemas.errors("cosim.SweepPoint", rows[0] | {"time.wall_s": "fast"})


def test_a_plug_in_kind_brings_its_schema_as_package_data(tmp_path, monkeypatch):
    """A plug-in found through its `cosim.kinds` entry point (a dist-info on sys.path, as pip
    leaves it) ships `schemas/cosim.PlugState.json`: the bridge finds it in its package."""
    pkg = tmp_path / "plug_kind"
    (pkg / "schemas").mkdir(parents=True)
    (pkg / "__init__.py").write_text(
        "from sim.core.registry import KindSpec\n"
        "SPEC = KindSpec(name='plug', config='plug_kind:C', kind='plug_kind:K')\n"
    )
    plug = {"title": "cosim.PlugState", "type": "object", "required": ["x"]}
    plug["properties"] = {"x": {"type": "number", "description": "position, m"}}
    (pkg / "schemas" / "cosim.PlugState.json").write_text(json.dumps(plug))
    info = tmp_path / "plug_kind-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: plug-kind\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[cosim.kinds]\nplug = plug_kind:SPEC\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    caches = [registry._plugins, schemas._kind_packages, schemas._file_text, schemas.schema]
    caches += [schemas.schema_bytes, schemas._validator]
    for cached in caches:
        cached.cache_clear()
    try:
        assert registry.package("plug") == "plug_kind"
        assert not schemas.is_placeholder("cosim.PlugState")
        assert schemas.errors("cosim.PlugState", {"x": 1.0}) == []
        assert schemas.errors("cosim.PlugState", {"x": "one"})
        assert schemas.is_placeholder("cosim.OtherState")  # none shipped: the fallback
    finally:
        monkeypatch.undo()
        for cached in caches:
            cached.cache_clear()
