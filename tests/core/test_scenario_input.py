"""Scenario input a new user gets wrong: non-finite numbers, duplicate keys, misspelt keys,
tolerances out of reason. Every one is refused with a located error that says what is wrong.
Built from the registry: every float field of every kind's example scenario is tried."""

from __future__ import annotations

import copy
import math
import typing
from typing import Any

import pytest
import yaml
from pydantic import BaseModel

from sim.core import registry
from sim.core.scenario import Override, ScenarioError, dump_scenario, parse_scenario
from tools.kind_check import example_text

KINDS = registry.names()
GRASP = """\
name: g
kind: grasp
seed: 1
object: {shape: rectangle, width: 0.2, height: 0.1}
closure: form
ga: {population: 12, generations: 2}
"""


def _takes_float(annotation: Any) -> bool:
    return annotation is float or any(_takes_float(a) for a in typing.get_args(annotation))


def _models(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for a in typing.get_args(annotation) for m in _models(a)]


def _float_paths(model: type[BaseModel], data: dict[str, Any]) -> list[tuple[Any, ...]]:
    """Paths of every float in `data` (a dumped config) and of every float field left None."""
    paths: list[tuple[Any, ...]] = []

    def values(v: Any, path: tuple[Any, ...], annotation: Any) -> None:
        if isinstance(v, float) or (v is None and _takes_float(annotation)):
            paths.append(path)
        elif isinstance(v, dict):
            known = _models(annotation)
            if known:
                best = max(known, key=lambda m: len(set(v) & set(m.model_fields)))
                fields(best, v, path)
        elif isinstance(v, list):
            for i, item in enumerate(v):
                values(item, (*path, i), annotation)

    def fields(m: type[BaseModel], d: dict[str, Any], path: tuple[Any, ...]) -> None:
        for name, info in m.model_fields.items():
            if name in d:
                values(d[name], (*path, name), info.annotation)

    fields(model, data, ())
    return paths


def _set(data: Any, path: tuple[Any, ...], value: float) -> None:
    for part in path[:-1]:
        data = data[part]
    data[path[-1]] = value


def _dotted(path: tuple[Any, ...]) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else part)
    return text


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_every_float_field_refuses_inf_and_nan_where_it_is_written(kind: str) -> None:
    text, where = example_text(registry.spec(kind))
    config = parse_scenario(text, where)
    data = yaml.safe_load(dump_scenario(config))
    paths = _float_paths(type(config), data)
    assert len(paths) > 10, paths  # the walk found the float fields
    spellings = [(math.inf, ".inf"), (-math.inf, "-.inf"), (math.nan, ".nan")]
    for n, path in enumerate(paths):
        value, spelled = spellings[n % 3]
        bad = copy.deepcopy(data)
        _set(bad, path, value)
        bad_text = yaml.safe_dump(bad, sort_keys=False)
        with pytest.raises(ScenarioError) as err:
            parse_scenario(bad_text, "s.yaml")
        found = [i for i in err.value.issues if i.field == _dotted(path)]
        assert found, (path, [str(i) for i in err.value.issues])
        issue = found[0]
        assert issue.message == f"must be a finite number, not {spelled}", str(issue)
        line = bad_text.splitlines()[issue.line - 1]
        assert spelled in line.lower(), (str(issue), line)


def test_non_finite_overrides_are_refused_naming_the_option() -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(GRASP, "s.yaml", ["verify.disp_tol=.inf"])
    assert str(err.value) == (
        "--set verify.disp_tol=.inf: verify.disp_tol: must be a finite number, not .inf"
    )
    with pytest.raises(ScenarioError) as err:
        parse_scenario(GRASP, "s.yaml", ["object.width=.NaN"])
    assert "not .nan" in str(err.value)


def test_an_option_is_named_as_typed_without_a_line_and_column() -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(GRASP, "s.yaml", [Override("seed=-3", "--seed -3")])
    assert str(err.value).startswith("--seed -3: seed: Input should be greater than or equal")


@pytest.mark.parametrize(
    ("text", "where", "first"),
    [
        (GRASP + "seed: 2\n", "7:1: seed", 3),  # top level, block style
        (
            GRASP.replace("{population: 12,", "{population: 12, population: 13,"),
            "6:22: ga.population",
            6,
        ),
        (GRASP + "verify:\n  force: 1.0\n  solutions: 2\n  force: 2.0\n", "10:3: verify.force", 8),
    ],
    ids=["top", "flow", "nested"],
)
def test_duplicate_keys_are_an_error_at_the_second_one(text: str, where: str, first: int) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "s.yaml")
    lines = [str(i) for i in err.value.issues]
    assert any(
        line.startswith(f"s.yaml:{where}") and f"(first at line {first})" in line for line in lines
    ), lines


@pytest.mark.parametrize(
    ("text", "field", "meant"),
    [
        (GRASP.replace("seed: 1", "sed: 1"), "sed", "seed"),
        (GRASP + "verify: {forse: 1.0}\n", "verify.forse", "force"),
        (GRASP.replace("width: 0.2", "widht: 0.2, width: 0.2"), "object.widht", "width"),
        (GRASP.replace("generations: 2", "generatons: 2"), "ga.generatons", "generations"),
    ],
    ids=["top", "section", "union member", "shared section"],
)
def test_a_misspelt_key_gets_did_you_mean(text: str, field: str, meant: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "s.yaml")
    found = {i.field: i.message for i in err.value.issues}
    assert found.get(field) == f"unknown key; did you mean {meant!r}?", found


def test_a_key_like_nothing_gets_no_guess() -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(GRASP + "zzz: 1\n", "s.yaml")
    assert [i.message for i in err.value.issues] == ["unknown key"]
    # a word that shares letters with a key is no typo of it (3 edits from 'closure')
    with pytest.raises(ScenarioError) as err:
        parse_scenario(GRASP + "colour: red\n", "s.yaml")
    assert [i.message for i in err.value.issues] == ["unknown key"]


@pytest.mark.parametrize(
    ("a", "b", "edits"),
    [("sed", "seed", 1), ("widht", "width", 1), ("colour", "closure", 3), ("", "ab", 2)],
)
def test_typo_distance_counts_a_swap_as_one_edit(a: str, b: str, edits: int) -> None:
    from sim.core.scenario import _typo_distance

    assert _typo_distance(a, b) == edits == _typo_distance(b, a)


@pytest.mark.parametrize(
    "override", ["verify.disp_tol=5", "verify.rot_tol=4", "min_spacing=1000", "finger_radius=1e6"]
)
def test_tolerances_have_upper_bounds(override: str) -> None:
    with pytest.raises(ScenarioError, match="less than or equal to"):
        parse_scenario(GRASP, "s.yaml", [override])
