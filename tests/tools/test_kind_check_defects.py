"""`cosim check` against a plug-in kind with one planted defect at a time
(tests/fixtures/faulty_kind): each defect passed the checker once without a word. The same
kind without a defect keeps the contract, so every finding below is the defect's."""

from __future__ import annotations

import importlib

import pytest
from typer.testing import CliRunner

from tests.fixtures.faulty_kind import site
from tools.cli import app
from tools.kind_check import check_kind

RUN = "a recorded run, twice, and its replay"


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    """The faulty kind registered for this module; makes a scenario file with a defect."""
    importlib.import_module("tools.runner")  # imported once, outside the tests
    added = site.enable(tmp_path_factory.mktemp("faulty-site"))
    folder = tmp_path_factory.mktemp("faulty-scenarios")

    def scenario(defect: str, kind: str = "faulty"):
        path = folder / f"{kind}-{defect}.yaml"
        path.write_text(f"name: faulty\nkind: {kind}\nseed: 1\ndefect: {defect}\n")
        return path

    yield scenario
    site.disable(added)


@pytest.mark.slow
def test_without_a_defect_the_kind_keeps_the_contract(faulty):
    report = check_kind("faulty", faulty("none"))
    assert report.ok, report.problems
    assert RUN in report.passed and not report.warnings


#: (defect, what the finding must say); each needs a run (the defect is in simulate())
RUN_DEFECTS = [
    ("twice", "simulation 0: 200 frames were both emitted and returned"),
    ("late", "the first /faulty/state frame is at t0 + 0.001 s, not at t0"),
    ("late_ends", "two /faulty/state frames at t0 + 0.2 s: one state per stamp"),
    ("no_t0", "frame at t0 -0.3 s lies outside the simulation's span"),
    ("numpy_bool", "summary.passed: numpy.bool is not JSON serializable"),
    ("unannounced", "/faulty/debug (cosim.FaultyState) is not announced: add"),
]


@pytest.mark.slow
@pytest.mark.parametrize(("defect", "finding"), RUN_DEFECTS, ids=[d for d, _ in RUN_DEFECTS])
def test_a_defect_in_the_simulation_is_found(faulty, defect, finding):
    report = check_kind("faulty", faulty(defect))
    (problem,) = report.problems
    assert problem.startswith(f"{RUN}: ") and finding in problem, problem
    assert "\n" not in problem and len(problem) < 300


@pytest.mark.slow
def test_an_exception_in_the_pre_step_names_the_line_of_the_kind_and_traceback_shows_all(faulty):
    args = ["check", "faulty", "--scenario", str(faulty("raise"))]
    done = CliRunner().invoke(app, args)
    assert done.exit_code == 1
    (fail,) = [line for line in done.output.splitlines() if line.startswith("FAIL")]
    line = int(fail.split("faulty_kind/kind.py:")[1].split()[0])
    source = (site.HERE / "faulty_kind" / "kind.py").read_text().splitlines()
    assert 'params["torqe"]' in source[line - 1]
    assert fail.endswith("in pre_step (--traceback for the whole trace)")
    assert "Traceback" not in done.output
    traced = CliRunner().invoke(app, [*args, "--traceback"])
    assert traced.exit_code == 1
    trace = traced.output[traced.output.index("Traceback (most recent call last)") :]
    assert 'params["torqe"]' in trace and "solve_dynamic" in trace


def test_an_unknown_cost_name_is_a_warning_naming_the_known_ones(faulty):
    report = check_kind("faulty", faulty("cost_name"), run=False)
    assert report.ok
    (warning,) = report.warnings
    assert "'integration_steps' is not a name the server caps" in warning
    for known in ("evaluations", "sim_steps", "control_steps", "lockstep_wait_s"):
        assert known in warning
    assert check_kind("faulty", faulty("none"), run=False).warnings == []


def test_the_cli_prints_the_warning_and_strict_fails_on_it(faulty):
    runner = CliRunner()
    args = ["check", "faulty", "--scenario", str(faulty("cost_name")), "--no-run"]
    done = runner.invoke(app, args)
    assert done.exit_code == 0, done.output
    assert "warning: cost(): 'integration_steps'" in done.output
    assert "keeps the contract (1 warning)" in done.output
    assert runner.invoke(app, [*args, "--strict"]).exit_code == 1


def test_an_invalid_action_schema_is_one_short_line(faulty):
    report = check_kind("faulty", faulty("action_schema"), run=False)
    (problem,) = report.problems
    assert problem == (
        "lockstep(): action_schema is not a JSON Schema (draft 2020-12): at "
        "properties/torque/type: 'numbr' is not valid under any of the given schemas"
    )


def test_a_decode_key_the_runner_sets_is_refused(faulty):
    report = check_kind("faulty", faulty("decode_key"), run=False)
    (problem,) = report.problems
    assert problem.startswith("problem: decode() returns 'stage', a key the runner sets")


def test_the_packaged_example_is_checked_when_a_scenario_is_given(faulty):
    report = check_kind("faulty_example", faulty("none", "faulty_example"), run=False)
    (problem,) = report.problems
    assert problem == (
        "example faulty_kind:broken.yaml validates: faulty_kind:broken.yaml:4:1: durration: "
        "unknown key; did you mean 'duration'?"
    )
    assert any(p.endswith("faulty_example-none.yaml validates") for p in report.passed)
    assert "problem" in report.passed  # the given scenario is still checked through


def test_a_packaged_example_that_is_not_package_data_says_so(faulty, monkeypatch):
    from sim.core import registry

    spec = registry.spec("faulty")
    missing = type(spec)(spec.name, spec.config, spec.kind, "faulty_kind:missing.yaml")
    monkeypatch.setattr(registry, "spec", lambda name: missing)
    report = check_kind("faulty", run=False)
    (problem,) = report.problems
    assert "faulty_kind:missing.yaml" in problem and "package data" in problem
