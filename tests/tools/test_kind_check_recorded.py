"""`check_kind(..., recorded=watched_run(...))`: the contract checked on a run made before
(the test suite's shared tiny runs) finds what a run of the checker's own finds, with the
planted defects of tests/fixtures/faulty_kind."""

from __future__ import annotations

import importlib

import pytest

from sim.core.scenario import load_scenario
from tests.fixtures.faulty_kind import site
from tools.kind_check import check_kind, watched_run

RUN = "a recorded run"


@pytest.fixture(scope="module")
def faulty(tmp_path_factory):
    """The faulty kind registered for this module; `faulty(defect)` is a watched run of a
    scenario with that defect."""
    runner = importlib.import_module("tools.runner")
    added = site.enable(tmp_path_factory.mktemp("faulty-site"))
    folder = tmp_path_factory.mktemp("faulty-runs")

    def recorded(defect: str, rerun: bool = False):
        """(only a sound run needs its .rrd: the watch stops the others first)"""
        path = folder / f"{defect}.yaml"
        path.write_text(f"name: faulty\nkind: faulty\nseed: 1\ndefect: {defect}\n")
        options = runner.RunOptions(out=folder / defect, rerun=rerun, plots=False)
        return watched_run(load_scenario(path), options)

    yield recorded
    site.disable(added)


@pytest.mark.slow
def test_a_sound_run_keeps_the_contract(faulty):
    run = faulty("none", rerun=True)
    assert run.error is None and run.calls >= 1
    report = check_kind("faulty", twice=False, recorded=run)
    assert report.ok, report.problems
    assert RUN in report.passed


@pytest.mark.parametrize(
    ("defect", "finding"),
    [
        ("late", "the first /faulty/state frame is at t0 + 0.001 s, not at t0"),
        ("twice", "simulation 0: 200 frames were both emitted and returned"),
    ],
)
def test_what_the_watch_found_in_the_run_is_the_finding(faulty, defect, finding):
    run = faulty(defect)
    assert run.outcome is None and finding in str(run.error)
    (problem,) = check_kind("faulty", twice=False, recorded=run).problems
    assert problem.startswith(f"{RUN}: ") and finding in problem, problem


def test_an_exception_of_the_kind_is_located_in_its_code(faulty):
    (problem,) = check_kind("faulty", twice=False, recorded=faulty("raise")).problems
    assert problem.startswith(f"{RUN}: KeyError") and "faulty_kind/kind.py:" in problem, problem


def test_a_run_of_another_kind_is_refused(faulty, tmp_path):
    scenario = tmp_path / "other.yaml"  # faulty_example's own example is broken on purpose
    scenario.write_text("name: faulty\nkind: faulty_example\nseed: 1\ndefect: none\n")
    report = check_kind("faulty_example", scenario, twice=False, recorded=faulty("none"))
    assert report.problems[-1] == (f"{RUN}: the run given is of kind 'faulty', not this kind"), (
        report.problems
    )
