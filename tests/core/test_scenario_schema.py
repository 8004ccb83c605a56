"""`sim/core/scenario.py` in detail: exact issue texts and locations, the size cap at its edge,
overrides (parsing, nesting, blame), loading from disk, and dumping the resolved scenario."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from sim.core.config import FieldValueError
from sim.core.scenario import (
    MAX_SCENARIO_BYTES,
    ScenarioError,
    ScenarioIssue,
    dump_scenario,
    load_scenario,
    parse_scenario,
)

GOOD = """\
name: t
kind: grasp
seed: 1
object:
  shape: rectangle
  width: 0.2
  height: 0.1
closure: form
boundary_points: 32
ga:
  population: 20
  generations: 5
"""
SWARM = """\
name: s
kind: swarm_capture
object:
  shape: {shape: rectangle, width: 0.6, height: 0.4}
obstacles:
  - {radius: 0.25, center: [0.5, 0.8], orbit: 0.9, speed: 0.25}
"""


def issues(text: str, overrides: list[str] | None = None, file: str = "s.yaml") -> list[str]:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, file, overrides)
    assert str(info.value) == "\n".join(str(i) for i in info.value.issues)
    return [str(i) for i in info.value.issues]


# ------------------------------------------------------------------------------- issues


def test_an_issue_prints_as_file_line_col_field_message() -> None:
    issue = ScenarioIssue("a.yaml", 3, 7, "ga.population", "too small")
    assert str(issue) == "a.yaml:3:7: ga.population: too small"


def test_field_value_error_points_at_its_field() -> None:
    assert issues(GOOD.replace("width: 0.2", "width: -0.2"))[0].startswith(
        "s.yaml:6:10: object.width:"
    )
    err = FieldValueError("a.b", "msg")
    assert "a.b" in str(err) and "msg" in str(err)


def test_a_type_error_names_line_column_field_and_pydantic_message() -> None:
    assert issues(GOOD.replace("population: 20", "population: many")) == [
        "s.yaml:11:15: ga.population: Input should be a valid integer, unable to parse string "
        "as an integer"
    ]


def test_an_unknown_key_points_at_the_key_itself() -> None:
    assert issues(GOOD.replace("  generations: 5", "  generations: 5\n  colour: red")) == [
        "s.yaml:13:3: ga.colour: unknown key"
    ]


def test_a_missing_field_points_at_its_parent_mapping() -> None:
    text = GOOD.replace("  width: 0.2\n", "")
    found = issues(text)
    assert any(i.startswith("s.yaml:5:3: object.width:") and "Field required" in i for i in found)


def test_list_items_are_indexed_in_brackets() -> None:
    bad = SWARM.replace("radius: 0.25", "radius: -0.25")
    found = issues(bad)
    assert any(i.startswith("s.yaml:6:14: obstacles[0].radius:") for i in found), found


def test_the_same_issue_is_reported_once() -> None:
    found = issues(GOOD.replace("population: 20", "population: many"))
    assert len(found) == len(set(found)) == 1


def test_value_error_prefix_is_dropped() -> None:
    found = issues(GOOD.replace("width: 0.2", "width: -0.2"))
    assert not any("Value error, " in i for i in found)


def test_yaml_errors_are_located() -> None:
    assert issues("name: t\nkind: grasp\nobject: [1, 2\n")[0].startswith("s.yaml:4:1: <yaml>: ")
    assert issues("name: t\n\tkind: grasp\n") == [
        "s.yaml:2:1: <yaml>: tab character in indentation; indent YAML with spaces"
    ]
    assert issues("name: [\n", file="f.yaml")[0].startswith("f.yaml:2:1: <yaml>:")


def test_a_yaml_error_without_a_mark_is_placed_at_the_start() -> None:
    # a tag the safe loader refuses: located at the tag
    found = issues("name: !!python/object:os.system ls\n")
    assert found[0].startswith("s.yaml:1:7: <yaml>:") and "constructor" in found[0]


@pytest.mark.parametrize("text", ["- a\n- b\n", "just text\n", "42\n", ""])
def test_a_scenario_must_be_a_mapping(text: str) -> None:
    assert issues(text) == ["s.yaml:1:1: <root>: expected a mapping of fields"]


def test_kind_is_required_and_must_be_known() -> None:
    assert issues(GOOD.replace("kind: grasp\n", "")) == ["s.yaml:1:1: kind: Field required"]
    (unknown,) = issues(GOOD.replace("kind: grasp", "kind: grsap"))
    assert unknown.startswith("s.yaml:2:7: kind: unknown kind 'grsap' (known: ")
    assert unknown.endswith("did you mean 'grasp'?")
    (number,) = issues(GOOD.replace("kind: grasp", "kind: 3"))
    assert number.startswith("s.yaml:2:7: kind: unknown kind 3")


# ------------------------------------------------------------------------------- size


def test_the_size_cap_is_inclusive() -> None:
    at_cap = GOOD + "#" * (MAX_SCENARIO_BYTES - len(GOOD.encode()))
    assert len(at_cap.encode()) == MAX_SCENARIO_BYTES == 256 * 1024
    assert parse_scenario(at_cap, "s.yaml").name == "t"
    over = at_cap + "#"
    assert issues(over) == ["s.yaml:1:1: <file>: larger than 262144 bytes"]


def test_the_size_is_counted_in_utf8_bytes() -> None:
    text = GOOD + "#" + "\u00e9" * ((MAX_SCENARIO_BYTES - len(GOOD.encode())) // 2)
    assert len(text) < MAX_SCENARIO_BYTES < len(text.encode())
    assert issues(text)[0].endswith("larger than 262144 bytes")


# ------------------------------------------------------------------------------- overrides


def test_overrides_set_nested_values_as_yaml() -> None:
    cfg = parse_scenario(GOOD, "s.yaml", ["ga.population=30", "object.width=0.3", "seed=7"])
    assert cfg.ga.population == 30 and cfg.object.width == 0.3 and cfg.seed == 7
    cfg = parse_scenario(GOOD, "s.yaml", ["refine.solutions=2"])  # a mapping not in the file
    assert cfg.refine.solutions == 2
    cfg = parse_scenario(GOOD, "s.yaml", ["description=a=b"])  # only the first = splits
    assert cfg.description == "a=b"
    cfg = parse_scenario(GOOD, "s.yaml", ["description="])  # empty: the empty string
    assert cfg.description == ""
    cfg = parse_scenario(GOOD, "s.yaml", [" ga.population =12"])  # spaces round the key
    assert cfg.ga.population == 12


def test_later_overrides_win() -> None:
    cfg = parse_scenario(GOOD, "s.yaml", ["ga.population=30", "ga.population=40"])
    assert cfg.ga.population == 40


@pytest.mark.parametrize("bad", ["nonsense", "=3", " =3"])
def test_an_override_needs_a_key_and_a_value(bad: str) -> None:
    assert issues(GOOD, [bad]) == [f"--set {bad}: <override>: expected a.b=value"]


def test_an_override_value_must_be_yaml() -> None:
    (found,) = issues(GOOD, ["ga.population=[1"])
    assert found.startswith("--set ga.population=[1: ga.population: value is not valid YAML")


def test_an_override_cannot_descend_into_a_value() -> None:
    assert issues(GOOD, ["seed.x=1"]) == ["--set seed.x=1: seed: is not a mapping"]
    assert issues(GOOD, ["ga.population.x=1"]) == [
        "--set ga.population.x=1: ga.population: is not a mapping"
    ]


def test_an_invalid_override_is_blamed_not_the_file() -> None:
    (found,) = issues(GOOD, ["ga.population=-1"])
    assert found.startswith("--set ga.population=-1: ga.population:")
    (found,) = issues(GOOD, ["ga.typo=3"])
    assert found == "--set ga.typo=3: ga.typo: unknown key"
    # an override of a whole mapping is blamed for an error inside it
    (found,) = issues(GOOD, ["ga={population: x}"])
    assert found.startswith("--set ga={population: x}: ga.population:")
    # an error elsewhere still points into the file
    bad = GOOD.replace("population: 20", "population: many")
    assert issues(bad, ["seed=3"])[0].startswith("s.yaml:11:15: ga.population:")
    # a field that merely shares a prefix with the override is not blamed on it
    assert any(i.startswith("s.yaml:11:15: ga.population:") for i in issues(bad, ["ga.pop=1"]))


def test_overrides_do_not_touch_the_text() -> None:
    cfg = parse_scenario(GOOD, "s.yaml", ["ga.population=30"])
    assert parse_scenario(GOOD, "s.yaml").ga.population == 20 != cfg.ga.population


# ------------------------------------------------------------------------------- files


def test_load_scenario_reads_and_validates_a_file(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text(GOOD)
    assert load_scenario(path).name == "t"
    assert load_scenario(str(path), ["seed=5"]).seed == 5
    path.write_text(GOOD.replace("population: 20", "population: x"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value.issues[0]).startswith(f"{path}:11:15: ga.population:")


def test_missing_unreadable_and_binary_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path / "nope.yaml")
    assert str(info.value) == f"{tmp_path / 'nope.yaml'}:1:1: <file>: No such file or directory"
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)  # a folder
    assert str(info.value).startswith(f"{tmp_path}:1:1: <file>: ")
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(binary)
    assert str(info.value) == f"{binary}:1:1: <file>: not UTF-8 text"


def test_dump_scenario_round_trips_with_defaults_filled_in() -> None:
    cfg = parse_scenario(GOOD, "s.yaml")
    text = dump_scenario(cfg)
    data = yaml.safe_load(text)
    assert list(data)[:3] == ["name", "kind", "description"]  # field order, not sorted
    assert data["refine"]["solutions"] == 4  # a default the file did not give
    assert dump_scenario(parse_scenario(text, "again.yaml")) == text
    swarm = parse_scenario(SWARM.replace("name: s", "name: s\ndescription: caf\u00e9"), "s.yaml")
    assert "caf\u00e9" in dump_scenario(swarm)  # unicode kept as text
    assert dump_scenario(parse_scenario(dump_scenario(swarm), "s.yaml")) == dump_scenario(swarm)
