"""Tests built from the registry: every registered kind, not only every YAML file, has an
example scenario, keeps the contract (`cosim check`: a recorded run, deterministic, replayed
identically) and refuses bad input with located errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.core import registry
from sim.core.scenario import ScenarioError, parse_scenario
from tools.kind_check import check_kind, example_text

KINDS = registry.names()
ROOT = Path(__file__).resolve().parents[1]


def test_the_built_in_kinds_are_registered():
    assert {"grasp", "swarm_capture", "push", "capture_and_push"} <= set(KINDS)


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_has_an_example_scenario_of_its_own(kind):
    found = example_text(registry.spec(kind))
    assert found is not None, f"{kind}: no example scenario"
    text, where = found
    assert parse_scenario(text, where).kind == kind


def _example_file(kind: str) -> Path | None:
    """The kind's example when it is one of cosim's scenario files (a tiny run of it is
    shared), else None."""
    example = registry.spec(kind).example
    if example and example.startswith("scenarios/"):
        return ROOT / example
    return None


def _by_example() -> list:
    """KINDS as parameters, each in the xdist group of its example's file, so its contract
    test runs on the worker that records that file's shared tiny run."""
    params = []
    for kind in KINDS:
        file = _example_file(kind)
        marks = [pytest.mark.xdist_group(file.stem)] if file else []
        params.append(pytest.param(kind, id=kind, marks=marks))
    return params


@pytest.mark.slow
@pytest.mark.parametrize("kind", _by_example())
def test_every_kind_keeps_the_contract(kind, tiny_watched):
    """`cosim check` on every registered kind, on one recorded run each: the example's
    shared tiny run (conftest's `tiny_watched`: its `simulate()` calls watched as the
    checker does), or a run of the checker's own for a kind whose example is no file of
    cosim's. That a second run of the same scenario gives the same result and frames is
    tested for every scenario file (each kind's example among them) by
    test_replay_every_scenario.py, and the checker's own determinism check by
    tests/tools/test_kind_check*.py."""
    file = _example_file(kind)
    recorded = tiny_watched(file) if file else None
    report = check_kind(kind, twice=False, recorded=recorded)
    assert report.ok, report.problems
    assert "a recorded run" in report.passed


def test_every_kinds_example_is_a_scenario_whose_replay_is_verified():
    """What the contract test above leaves to test_replay_every_scenario.py is there: every
    built-in kind's example is one of scenarios/*.yaml."""
    from tests.conftest import SCENARIOS

    files = {p.resolve() for p in SCENARIOS}
    for kind in KINDS:
        example = registry.spec(kind).example
        if example and example.startswith("scenarios/"):
            assert (ROOT / example).resolve() in files, kind


#: (override, the field the located error must name); every kind has these sections
BAD = [
    ("seed=-1", "seed"),
    ("seed=one", "seed"),
    ("name=no spaces please", "name"),
    ("ga.population=2", "ga.population"),
    ("ga.generations=0", "ga.generations"),
    ("refine.solutions=-1", "refine.solutions"),
    ("verify.solutions=-1", "verify.solutions"),
    ("bogus_key=1", "bogus_key"),
]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("override", "field"), BAD)
def test_bad_input_is_refused_with_a_located_error(kind, override, field):
    text, where = example_text(registry.spec(kind))
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, where, [override])
    (issue,) = [i for i in err.value.issues if i.field == field]
    assert issue.file == f"--set {override}" and issue.message


@pytest.mark.parametrize("kind", KINDS)
def test_an_unknown_key_in_the_file_is_located_at_its_line(kind):
    text, where = example_text(registry.spec(kind))
    text = text.rstrip("\n") + "\nsurplus_field: 3\n"
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, where)
    (issue,) = err.value.issues
    assert (issue.line, issue.field, issue.message) == (
        text.count("\n"),
        "surplus_field",
        "unknown key",
    )
