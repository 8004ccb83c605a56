"""The yardstick's own process (tools.yardstick): the same exact set as enumerating here, its
failure reported with its reason, and stopped when the run no longer needs it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from optim.exact import solve_exact
from sim.core.scenario import load_scenario
from sim.kinds.grasp.problem import GraspProblem
from tests.conftest import wait_until
from tools.yardstick import ExactBeside

ROOT = Path(__file__).resolve().parents[2]
RECT = ROOT / "scenarios" / "grasp_form_rectangle.yaml"


def test_the_child_finds_the_exact_set_found_here() -> None:
    config = load_scenario(RECT, ["boundary_points=24"])
    timing: dict[str, float] = {}
    beside = ExactBeside(config).result(timing)
    here = solve_exact(GraspProblem(config), limit=config.ga.exact_limit)
    assert np.array_equal(beside.X, here.X) and np.array_equal(beside.F, here.F)
    assert beside.feasible.any() and beside.n_evals == here.n_evals
    assert {"exact_s", "exact_wait_s", "exact_evals"} <= set(timing)


def test_a_failing_child_says_why() -> None:
    config = load_scenario(RECT, ["ga.exact_limit=10"])  # C(64, 4) subsets will not fit
    with pytest.raises(RuntimeError, match=r"beside the GA failed: ValueError: C\(64, 4\)"):
        ExactBeside(config).result({})


def test_close_stops_a_child_still_at_work() -> None:
    config = load_scenario(RECT, ["boundary_points=90"])  # C(90, 4) = 2.6 M: seconds of work
    beside = ExactBeside(config)
    proc = beside._proc
    assert proc is not None and proc.poll() is None
    beside.close()
    assert wait_until(lambda: proc.poll() is not None)
    assert proc.returncode == -9  # killed, not finished (nor failed)
    beside.close()  # twice is once
