"""Progress inside a stage: IPOPT's iterations ("ipopt n/max_iter", ending where it
stopped), the walk's NLP built step by step ("steps k/n"), and the plain-text progress
timing a stage that comes again (the next solution's IPOPT) afresh."""

from __future__ import annotations

import numpy as np
import pytest

from optim.refine import refine
from sim.core.progress import report, reporting
from sim.kinds.biped.walk.problem import WalkProblem
from tests.kinds.biped.test_walk_transitions import _two_steps
from tests.optim.test_refine_toy import MIN, bowl_nlp
from tools import cli


def test_nothing_bound_nothing_reported():
    report("ipopt", 1, 2)  # no display bound: no error, nothing to see


def test_ipopt_iterations_are_reported_and_the_stage_ends_where_ipopt_stopped():
    seen: list[tuple] = []
    with reporting(lambda *a: seen.append(a)):
        r = refine(bowl_nlp([4.0, -3.0]), MIN, max_iter=50)
    ipopt = [s for s in seen if s[0] == "ipopt"]
    assert ipopt[0] == ("ipopt", 0, 50)
    dones = [d for _, d, _ in ipopt[:-1]]
    assert dones == sorted(dones) and all(t == 50 for _, _, t in ipopt[:-1])
    assert ipopt[-1] == ("ipopt", r.iterations, r.iterations)  # finished, not left at n/50
    assert r.iterations >= 1


def test_the_walk_reports_each_steps_nlp_as_it_is_built():
    configs, Ps = _two_steps()
    problem = WalkProblem(configs, [None, None], None)  # steps and model: not used to build
    seen: list[tuple] = []
    with reporting(lambda *a: seen.append(a)):
        problem.refinement(np.concatenate(Ps)[None])
    assert [s for s in seen if s[0] == "steps"] == [
        ("steps", 0, 2),
        ("steps", 1, 2),
        ("steps", 2, 2),
    ]


def test_plain_progress_times_a_stage_that_comes_again_afresh(monkeypatch):
    lines: list[str] = []
    monkeypatch.setattr(cli.err, "print", lambda text, **kw: lines.append(text))
    clock = iter([0.0, 10.0, 10.0, 100.0, 101.0])
    monkeypatch.setattr(cli.time, "monotonic", lambda: next(clock))
    stages = cli._StageLines()
    stages("ipopt", 0, 5)
    stages("ipopt", 5, 5)  # 10 s
    stages("ipopt", 5, 5)  # where IPOPT stopped, after its last iteration: said once
    stages("ipopt", 0, 5)  # the next solution, at 100 s
    stages("ipopt", 3, 3)  # 1 s later
    assert lines == [
        "ipopt 0/5",
        "ipopt 5/5 done in 10.0 s",
        "ipopt 0/5",
        "ipopt 3/3 done in 1.0 s",
    ]


@pytest.mark.slow
def test_a_run_shows_ipopt_moving_inside_its_refine_stage(tmp_path):
    from pathlib import Path

    from sim.core.scenario import load_scenario
    from tools.runner import RunOptions, run_config

    root = Path(__file__).resolve().parents[2]
    sets = ["ga.population=8", "ga.generations=3", "refine.solutions=1", "verify.solutions=0"]
    config = load_scenario(root / "scenarios" / "grasp_form_rectangle.yaml", sets)
    seen: list[tuple] = []
    options = RunOptions(out=tmp_path / "r", mcap=False, rerun=False, plots=False)
    options.progress = lambda *a: seen.append(a)
    run_config(config, options)
    stages = [s[0] for s in seen]
    first, last = stages.index("refine"), len(stages) - 1 - stages[::-1].index("refine")
    assert "ipopt" in stages[first:last]  # between "refine 0/1" and "refine 1/1"


def test_progress_bars_time_a_stage_that_comes_again_afresh():
    now = [0.0]
    bars = cli._StageBars()
    bars.bar.get_time = lambda: now[0]
    bars("ipopt", 0, 5)
    now[0] = 10.0
    bars("ipopt", 5, 5)
    now[0] = 100.0
    bars("ipopt", 0, 5)  # the next solution
    now[0] = 101.0
    bars("ipopt", 3, 3)
    (task,) = bars.bar.tasks
    assert task.finished and task.elapsed == 1.0
