"""IPOPT refinement never loses to its GA seed, and does improve somewhere."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from optim.ga import run_ga
from optim.refine import dominates_or_equals, refine
from optim.select import spread
from sim.core.scenario import load_scenario
from sim.kinds.grasp.problem import GraspProblem

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["grasp_form_rectangle", "grasp_form_star", "grasp_force_triangle"]
)
def test_refined_dominates_or_equals_seed(name: str) -> None:
    # a short GA leaves room to improve (after 40 generations the force-closure front has
    # none left for IPOPT among these four)
    cfg = load_scenario(SCENARIOS / f"{name}.yaml", ["ga.generations=15"])
    problem = GraspProblem(cfg)
    ga = run_ga(problem, population=60, generations=15, seed=cfg.seed)
    assert ga.feasible.any()
    F = ga.F[ga.feasible]
    X = ga.X[ga.feasible]
    improved = 0
    for i in spread(F, problem.objectives, 4):
        r = refine(problem.refinement(X[i]), problem.objectives)
        assert r.feasible
        assert dominates_or_equals(r.F, F[i], problem.objectives)
        improved += r.improved
        # the decoded contacts evaluate to the reported objectives
        P = np.array([[c["point"] for c in r.decoded["contacts"]]])
        N = np.array([[c["normal"] for c in r.decoded["contacts"]]])
        np.testing.assert_allclose(problem.evaluate_contacts(P, N).F[0], r.F)
    assert improved >= 1


def test_dominance_helper() -> None:
    from sim.core.problem import Objective

    objs = (Objective("a", "max"), Objective("b", "min"))
    assert dominates_or_equals(np.array([2.0, 1.0]), np.array([1.0, 1.0]), objs)
    assert dominates_or_equals(np.array([1.0, 1.0]), np.array([1.0, 1.0]), objs)
    assert not dominates_or_equals(np.array([2.0, 1.1]), np.array([1.0, 1.0]), objs)
