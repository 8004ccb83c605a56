"""The rover's GA problem: vectorised evaluation, single-objective variants, decoding, the
lecture's table, determinism; and its CasADi refinement (seeded at the GA path exactly,
never worse, better on a wiggly path)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from optim.ga import run_ga
from optim.refine import refine
from optim.single import SingleObjective
from sim.kinds.rover.config import OBJECTIVE_NAMES
from sim.kinds.rover.problem import CONSTRAINTS, WEIGHT_NAMES, RoverProblem
from sim.kinds.rover.table import trend

W = np.array(
    [[8.0, 1.0, 1.0, 3.0], [2.0, 5.0, 0.0, 9.0], [5.0, 0.2, 4.0, 0.0], [0.1, 9.0, 9.0, 9.0]]
)


def test_evaluate_shapes_and_single_variants(hilly) -> None:
    p = RoverProblem(hilly)
    ev = p.evaluate(W)
    assert ev.F.shape == (4, 4) and ev.G.shape == (4, len(CONSTRAINTS))
    assert np.all(np.isfinite(ev.F)) and np.all(np.isfinite(ev.G))
    for j, name in enumerate(OBJECTIVE_NAMES):
        single = p.single(name)
        assert [o.name for o in single.objectives] == [name]
        assert single.terrain is p.terrain
        assert single.evaluate(W).F[:, 0] == pytest.approx(ev.F[:, j])
    again = RoverProblem(hilly).evaluate(W)  # same seed, same numbers
    assert np.array_equal(again.F, ev.F) and np.array_equal(again.G, ev.G)


def test_objectives_are_sums_of_their_segments(hilly) -> None:
    p = RoverProblem(hilly)
    ro, m = p.judge(W[:1])
    prof = p.evaluator.profile(ro.path(0))
    assert prof["per_segment"].sum(axis=0) == pytest.approx(m.F[0])
    assert m.F[0, 3] == pytest.approx(prof["L"].sum())  # f4 is the 3D length
    assert m.F[0, 3] >= np.linalg.norm(np.subtract(hilly.goal, hilly.start))


def test_decode_is_json_and_says_why_infeasible(hilly) -> None:
    p = RoverProblem(hilly)
    ev = p.evaluate(W)
    for x, g in zip(W, ev.G, strict=True):
        d = p.decode(x)
        json.dumps(d)
        assert len(d["path"][0]) == 3 and set(d["all_objectives"]) == set(OBJECTIVE_NAMES)
        assert bool(d["infeasible_because"]) == bool(np.any(g > 0))
    bad = p.decode(W[3])  # attraction drowned: never gets there
    assert not bad["planner"]["arrived"] and "goal" in bad["infeasible_because"][0]


def test_ga_and_the_single_objective_runs(hilly) -> None:
    p = RoverProblem(hilly)
    res = run_ga(p, population=12, generations=4, seed=1)
    assert res.F.shape[1] == 4 and res.feasible.any()
    rows = []
    for j, name in enumerate(OBJECTIVE_NAMES):
        single = run_ga(SingleObjective(p, j), population=8, generations=3, seed=1)
        weights = dict(zip(WEIGHT_NAMES, single.X[0], strict=True))
        assert p.single(name).evaluate(single.X[:1]).F[0, 0] == pytest.approx(single.F[0, 0])
        rows.append({"optimised": name, "weights": weights})
    t = trend(rows)
    assert set(t["rows"]) == set(OBJECTIVE_NAMES) and isinstance(t["holds"], bool)
    w = {"w1": 9.0, "w2": 1.0, "w3": 0.5, "w4": 3.0}
    assert trend([{"optimised": "f1", "weights": w}])["holds"]
    assert not trend([{"optimised": "f1", "weights": w | {"w2": 4.0}}])["holds"]


@pytest.mark.slow
def test_refinement_starts_at_the_ga_path_and_improves_power(hilly) -> None:
    p = RoverProblem(hilly).single("f3")
    x = np.array([6.0, 2.0, 3.0, 6.0])
    nlp = p.refinement(x)
    seed = nlp.exact(nlp.w0[None])
    ga = p.evaluate(x[None])
    assert np.array_equal(seed.F, ga.F) and np.array_equal(seed.G, ga.G)
    # the twin takes the friction circle in one smooth pass: 15 % off here
    assert nlp.info["smooth_seed"]["f3"] == pytest.approx(ga.F[0, 0], rel=0.2)
    r = refine(nlp, p.objectives, max_iter=40)
    assert r.F[0] < 0.98 * ga.F[0, 0] and r.improved  # measured: about 5 % here
    assert r.feasible or not bool(np.all(ga.G <= 0))
    d = r.decoded
    assert (
        d["all_objectives"]["f3"] == pytest.approx(r.F[0]) and len(d["path"]) == nlp.info["points"]
    )


def test_same_seed_same_front(hilly) -> None:
    a = run_ga(RoverProblem(hilly), population=8, generations=3, seed=4)
    b = run_ga(RoverProblem(hilly), population=8, generations=3, seed=4)
    assert np.array_equal(a.X, b.X) and np.array_equal(a.F, b.F)
