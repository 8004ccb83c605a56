"""The gait parametrisation, the ZMP, the GA Problem and its IPOPT refinement."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from optim.ga import run_ga
from optim.refine import refine
from sim.core.scenario import parse_scenario
from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import gait
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.problem import CONSTRAINTS, BipedProblem
from sim.kinds.biped.refine import smooth_work
from sim.kinds.biped.zmp import zmp
from tools.biped_optimise import optimise_step

pytestmark = pytest.mark.xdist_group("test_biped_gait")  # one worker: module fixtures once

TINY = ["seed=2", "ga.population=24", "ga.generations=15", "refine.max_iter=60"]


@pytest.fixture(scope="module")
def config():

    return parse_scenario("name: t\nkind: biped\n", overrides=TINY)


@pytest.fixture(scope="module")
def problem(config):
    return BipedProblem(config)


@pytest.fixture(scope="module")
def solved(config, problem):
    return optimise_step(config, problem=problem)


@pytest.mark.slow
def test_optimised_step_is_feasible_and_better_than_its_ga_seed(solved) -> None:
    assert solved.feasible
    assert solved.decoded["violated"] == []
    assert solved.decoded["zmp_margin"] > 0
    assert solved.decoded["zmp_margin_dense"] > 0  # inside between the GA's samples too
    assert solved.work <= solved.seed_work + 1e-9
    assert 1.0 < solved.work < 50.0  # J per step of a 25 kg robot


@pytest.mark.slow
def test_step_is_periodic_and_mirror_symmetric(problem, solved) -> None:
    """theta_right(t) = theta_left(t - t_c): the end of a step is the start of the next with
    the legs swapped, in angle and in rate."""
    s = problem.setup
    ev = gait.evaluate_at(s, solved.P, np.array([0.0, s.T]))
    q, qd = ev["q"], ev["qd"]
    np.testing.assert_allclose(q[1, 0:6], q[0, 6:12], atol=1e-6)
    np.testing.assert_allclose(q[1, 6:12], q[0, 0:6], atol=1e-6)
    np.testing.assert_allclose(qd[1, 0:6], qd[0, 6:12], atol=1e-3)
    np.testing.assert_allclose(qd[1, 6:12], qd[0, 0:6], atol=1e-3)


def test_ik_puts_the_feet_where_the_gait_says(problem, solved) -> None:
    s, m = problem.setup, problem.setup.model
    P = [np.float64(v) for v in solved.P]
    for seg, u in ((0, 0.5), (1, 0.3), (2, 0.7), (3, 0.5)):
        ta, tb = gait.segment_span(s, P[0], seg)
        t = ta + u * (tb - ta)
        q, _ = gait.joint_angles(sp.NP, s, P, seg, t)
        pel = gait.pelvis(sp.NP, s, P, seg, t)
        kin = dy.forward_kinematics(sp.NP, m, pel.p, pel.R, q)
        st = gait.ankle_of(s, sp.const_vec(s.stance.sole), gait._const_mat(s.stance.rotation))
        np.testing.assert_allclose(np.asarray(kin.p[6], float), st, atol=1e-9)
        sole, rot = gait.swing_foot(sp.NP, s, P, seg, t)
        np.testing.assert_allclose(
            np.asarray(kin.p[12], float), gait.ankle_of(s, sole, rot), atol=1e-9
        )


def test_zmp_of_a_body_at_rest_is_under_its_centre_of_mass(problem) -> None:
    support = problem.setup.supports["ssp"]
    com, weight = (0.02, -0.01, 0.6), 250.0
    p0 = (0.1, 0.2, 0.5)
    f0 = (0.0, 0.0, weight)
    n0 = sp.cross(sp.sub(com, p0), f0)
    z = zmp(sp.NP, support, p0, f0, n0)
    assert z.local == pytest.approx((0.02, -0.01))
    assert z.margin == pytest.approx(min(0.12 - 0.02, 0.02 + 0.06, 0.05 - 0.01, 0.05 + 0.01))


def test_work_is_the_sum_over_joints_and_converges_with_samples(problem, solved) -> None:
    d = solved.decoded
    assert d["work"] == pytest.approx(sum(j["work"] for j in d["joints"].values()), rel=1e-9)
    fine = problem.step(solved.P[None], gait.segment_samples(256)).work()[0]
    assert d["work"] == pytest.approx(fine, rel=0.05)


def test_smooth_work_bounds_the_exact_work_from_above(problem, solved) -> None:
    exact = problem.evaluate(solved.P[None]).F[0, 0]
    smooth = smooth_work(problem, solved.P)
    assert exact <= smooth <= exact + 0.1 * 14 * problem.setup.T + 1e-6


def test_numpy_and_casadi_give_the_same_sample(problem, solved) -> None:
    s = problem.setup
    P = ca.SX.sym("P", 9)
    out = gait.sample(sp.CA, s, [P[k] for k in range(9)], 1, 0.4)
    f = ca.Function("f", [P], [ca.vertcat(*out["tau"], *out["zmp"], out["margin"])])
    got = np.asarray(f(solved.P), float).ravel()
    ref = gait.sample(sp.NP, s, [np.float64(v) for v in solved.P], 1, np.float64(0.4))
    want = np.array([*ref["tau"], *ref["zmp"], ref["margin"]], float)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_population_is_evaluated_as_one_array(problem, solved) -> None:
    rng = np.random.default_rng(0)
    X = problem.xl + (problem.xu - problem.xl) * rng.random((7, problem.n_var))
    X[0] = solved.P
    ev = problem.evaluate(X)
    assert ev.F.shape == (7, 1) and ev.G.shape == (7, len(CONSTRAINTS))
    for i in range(7):
        one = problem.evaluate(X[i : i + 1])
        np.testing.assert_allclose(one.F[0], ev.F[i], rtol=1e-12)
        np.testing.assert_allclose(one.G[0], ev.G[i], rtol=1e-12, atol=1e-12)


def test_ga_is_deterministic(problem) -> None:
    a = run_ga(problem, population=12, generations=3, seed=5)
    b = run_ga(problem, population=12, generations=3, seed=5)
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.F, b.F)


def test_refinement_is_never_worse_than_its_seed(problem) -> None:
    res = run_ga(problem, population=16, generations=6, seed=1)
    seed = res.X[0]
    r = refine(problem.refinement(seed), problem.objectives, max_iter=8)
    seed_ev = problem.evaluate(seed[None])
    assert r.F[0] <= seed_ev.F[0, 0] + 1e-9
    if seed_ev.feasible[0]:
        assert r.feasible


def test_warm_start_skips_the_ga_and_does_not_lose(config, problem, solved) -> None:
    warm = optimise_step(
        config.model_copy(update={"refine": config.refine.model_copy(update={"max_iter": 5})}),
        warm_start=solved.P,
        problem=problem,
    )
    assert np.allclose(warm.seed_P, solved.P)
    assert warm.feasible and warm.work <= solved.work + 1e-9


@pytest.mark.slow
def test_a_foot_too_small_for_the_zmp_is_an_infeasible_result_with_its_reason() -> None:
    cfg = parse_scenario(
        "name: t\nkind: biped\nrobot:\n  foot: {l_af: 0.01, l_ab: 0.01, l_fw: 0.01}\n"
        "gait: {foot_spacing: 0.16}\n",
        overrides=["ga.population=12", "ga.generations=3", "refine.max_iter=3"],
    )
    res = optimise_step(cfg)
    assert not res.feasible
    assert "zmp" in res.decoded["violated"]
    assert res.decoded["constraints"]["zmp"] > 0


@pytest.mark.slow
def test_same_seed_same_step(config, problem, solved) -> None:
    again = optimise_step(config, problem=BipedProblem(config))
    np.testing.assert_array_equal(again.P, solved.P)
    assert again.work == solved.work


@pytest.mark.slow
def test_a_slope_the_zmp_cannot_satisfy_is_an_infeasible_result_with_its_reason() -> None:
    cfg = parse_scenario(
        "name: t\nkind: biped\nterrain: {type: slope, angle: 0.45, mu: 2.0}\n",
        overrides=["ga.population=12", "ga.generations=3", "refine.max_iter=3"],
    )
    res = optimise_step(cfg)
    assert not res.feasible
    assert "zmp" in res.decoded["violated"]
    assert np.isfinite(res.work)
