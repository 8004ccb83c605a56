"""`optim/refine.py` on small NLPs solved by hand: IPOPT's optimum when the smooth model is
exact, the backtracking step when it over-promises, and never a loss to the seed."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from optim.refine import Refined, dominates_or_equals, refine, refine_stages
from sim.core.problem import NLP, Evaluation, Objective

MIN = (Objective("d2", "min"),)


def bowl_nlp(w0, exact_extra=None, constraint=None, sense="min", g=None) -> NLP:
    """Smooth objective (w0 - 1)^2 + (w1 - 1)^2 (negated when maximised) on [-5, 5]^2.

    `exact` judges candidates with the same formula plus `exact_extra(W)` and constraint
    values `constraint(W)` (feasible where <= 0): the non-smooth truth the model misses."""
    w = ca.SX.sym("w", 2)
    f = (w[0] - 1) ** 2 + (w[1] - 1) ** 2
    if sense == "max":
        f = -f

    def exact(W: np.ndarray) -> Evaluation:
        W = np.atleast_2d(W)
        d = ((W - 1.0) ** 2).sum(axis=1)
        if exact_extra is not None:
            d = d + exact_extra(W)
        F = (-d if sense == "max" else d)[:, None]
        G = constraint(W)[:, None] if constraint is not None else np.zeros((len(W), 0))
        return Evaluation(F=F, G=G)

    gexpr, lbg, ubg = g if g is not None else (ca.SX(0, 1), np.zeros(0), np.zeros(0))
    return NLP(
        w=w,
        w0=np.asarray(w0, float),
        lbw=np.full(2, -5.0),
        ubw=np.full(2, 5.0),
        objectives=[f],
        g=gexpr,
        lbg=lbg,
        ubg=ubg,
        exact=exact,
        decode=lambda v: {"w": [float(x) for x in v]},
    )


def test_an_exact_model_reaches_the_optimum_in_one_full_step() -> None:
    r = refine(bowl_nlp([0.0, 0.0]), MIN)
    assert isinstance(r, Refined)
    np.testing.assert_allclose(r.w, [1.0, 1.0], atol=1e-6)
    assert r.F[0] == pytest.approx(0.0, abs=1e-10)
    assert r.step == 1.0 and r.improved and r.feasible
    assert r.decoded == {"w": [float(x) for x in r.w]}
    assert r.status == "Solve_Succeeded" and r.iterations > 0
    assert r.G.shape == (0,)


def test_an_over_promising_model_is_cut_back_to_the_longest_step_that_wins() -> None:
    """Truth = model + 10 max(0, w0 - 0.3). Along w = t (1, 1): t = 1 gives 7, t = 0.5 gives
    0.5 + 2 = 2.5, both worse than the seed's 2; t = 0.25 gives 2 (0.75)^2 = 1.125: taken."""
    nlp = bowl_nlp([0.0, 0.0], exact_extra=lambda W: 10 * np.maximum(0.0, W[:, 0] - 0.3))
    r = refine(nlp, MIN)
    assert r.step == 0.25
    np.testing.assert_allclose(r.w, [0.25, 0.25], atol=1e-6)
    assert r.F[0] == pytest.approx(1.125, abs=1e-5) and r.improved


def test_a_step_that_breaks_a_constraint_the_seed_meets_is_refused() -> None:
    """Truth: feasible only while w0 <= 0.6. t = 1 (w0 = 1) is infeasible; t = 0.5 is the
    longest feasible step, and it improves 2 -> 0.5."""
    nlp = bowl_nlp([0.0, 0.0], constraint=lambda W: W[:, 0] - 0.6)
    r = refine(nlp, MIN)
    assert r.step == 0.5 and r.feasible
    assert r.F[0] == pytest.approx(0.5, abs=1e-5)
    assert r.G[0] == pytest.approx(0.5 - 0.6, abs=1e-6)


def test_an_infeasible_seed_takes_any_step_that_does_not_lose() -> None:
    """The seed breaks the (truth's) constraint and so does every step: feasibility cannot be
    lost, so the full step is taken."""
    nlp = bowl_nlp([0.0, 0.0], constraint=lambda W: 5.0 - W[:, 0])
    r = refine(nlp, MIN)
    assert r.step == 1.0 and not r.feasible and r.improved


def test_when_nothing_wins_the_seed_itself_comes_back() -> None:
    """Truth = model + 100 |w - w_seed|: every step away loses, so the seed is returned."""
    nlp = bowl_nlp([0.0, 0.0], exact_extra=lambda W: 100 * np.abs(W).sum(axis=1))
    r = refine(nlp, MIN)
    assert r.step == 0.0 and not r.improved
    np.testing.assert_array_equal(r.w, [0.0, 0.0])
    assert r.F[0] == 2.0


def test_a_seed_at_the_optimum_is_not_called_improved() -> None:
    r = refine(bowl_nlp([1.0, 1.0]), MIN)
    assert r.F[0] == pytest.approx(0.0) and not r.improved
    np.testing.assert_allclose(r.w, [1.0, 1.0], atol=1e-9)


def test_a_maximised_objective_is_refined_upwards() -> None:
    r = refine(bowl_nlp([3.0, -1.0], sense="max"), (Objective("q", "max"),))
    assert r.F[0] == pytest.approx(0.0, abs=1e-10) and r.improved  # from -8 up to 0
    np.testing.assert_allclose(r.w, [1.0, 1.0], atol=1e-6)


def test_no_objective_may_get_worse() -> None:
    """Two objectives, (w0 - 1)^2 and w1^2 from (0, 1): the first wants w0 = 1, the second
    w1 = 0; neither may exceed its seed value, and their normalised sum falls."""
    w = ca.SX.sym("w", 2)
    objs = [(w[0] - 1) ** 2, w[1] ** 2]

    def exact(W):
        W = np.atleast_2d(W)
        return Evaluation(
            F=np.column_stack([(W[:, 0] - 1) ** 2, W[:, 1] ** 2]), G=np.zeros((len(W), 0))
        )

    nlp = NLP(
        w,
        np.array([0.0, 1.0]),
        np.full(2, -5.0),
        np.full(2, 5.0),
        objs,
        ca.SX(0, 1),
        np.zeros(0),
        np.zeros(0),
        exact,
        lambda v: {},
    )
    senses = (Objective("a", "min"), Objective("b", "min"))
    r = refine(nlp, senses)
    assert np.all(r.F - 1e-12 <= 1.0)  # neither worse than at the seed (1, 1)
    np.testing.assert_allclose(r.F, [0.0, 0.0], atol=1e-8)


def test_smooth_constraints_are_kept() -> None:
    """With the smooth constraint w0 + w1 <= 1 the optimum of the bowl is (0.5, 0.5)."""
    w = ca.SX.sym("w", 2)
    nlp = bowl_nlp([0.0, 0.0])
    nlp.w = w
    nlp.objectives = [(w[0] - 1) ** 2 + (w[1] - 1) ** 2]
    nlp.g, nlp.lbg, nlp.ubg = w[0] + w[1], np.array([-np.inf]), np.array([1.0])
    r = refine(nlp, MIN)
    np.testing.assert_allclose(r.w, [0.5, 0.5], atol=1e-6)
    assert r.F[0] == pytest.approx(0.5, abs=1e-6)


def test_bounds_are_kept() -> None:
    nlp = bowl_nlp([0.0, 0.0])
    nlp.ubw = np.array([0.2, 5.0])
    r = refine(nlp, MIN)
    np.testing.assert_allclose(r.w, [0.2, 1.0], atol=1e-6)


def test_the_iteration_limit_is_passed_to_ipopt() -> None:
    r = refine(bowl_nlp([0.0, 0.0]), MIN, max_iter=0)
    assert r.iterations == 0 and r.status == "Maximum_Iterations_Exceeded"


def test_dominates_or_equals() -> None:
    objs = (Objective("a", "max"), Objective("b", "min"))
    assert dominates_or_equals(np.array([2.0, 1.0]), np.array([1.0, 1.0]), objs)
    assert dominates_or_equals(np.array([1.0, 1.0]), np.array([1.0, 1.0]), objs)
    assert not dominates_or_equals(np.array([2.0, 1.1]), np.array([1.0, 1.0]), objs)
    assert not dominates_or_equals(np.array([0.9, 0.5]), np.array([1.0, 1.0]), objs)
    # within rtol (relative to max(1, |b|)) counts as equal, beyond it does not
    assert dominates_or_equals(np.array([1.0, 1.0 + 5e-10]), np.array([1.0, 1.0]), objs)
    assert not dominates_or_equals(np.array([1.0, 1.0 + 2e-9]), np.array([1.0, 1.0]), objs)
    assert dominates_or_equals(np.array([1.0, 1e6 + 5e-4]), np.array([1.0, 1e6]), objs)
    assert not dominates_or_equals(np.array([1.0, 1e6 + 2e-3]), np.array([1.0, 1e6]), objs)
    assert dominates_or_equals(np.array([1.0, 1.1]), np.array([1.0, 1.0]), objs, rtol=0.2)
    assert type(dominates_or_equals(np.ones(2), np.ones(2), objs)) is bool


def test_the_lower_bounds_of_variables_and_constraints_hold() -> None:
    """The bowl's optimum (1, 1) lies below lbw = 2: IPOPT stops at the bound; with
    w0 + w1 >= 3 (lbg) instead, at (1.5, 1.5)."""
    nlp = replace(bowl_nlp([3.0, 3.0]), lbw=np.full(2, 2.0))
    r = refine(nlp, MIN)
    np.testing.assert_allclose(r.w, [2.0, 2.0], atol=1e-6)
    bowl = bowl_nlp([3.0, 3.0])
    nlp = replace(bowl, g=bowl.w[0] + bowl.w[1], lbg=np.array([3.0]), ubg=np.array([np.inf]))
    r = refine(nlp, MIN)
    np.testing.assert_allclose(r.w, [1.5, 1.5], atol=1e-6)


@pytest.mark.parametrize(("limit", "step"), [(0.2, 0.125), (0.1, 0.0625), (0.05, 0.03125)])
def test_the_line_search_takes_the_longest_short_step_that_is_feasible(limit, step) -> None:
    """Feasible only while w0 <= limit: from (0, 0) towards (1, 1), the longest halving step
    that stays feasible is taken, down to 1/32."""
    r = refine(bowl_nlp([0.0, 0.0], constraint=lambda W: W[:, 0] - limit), MIN)
    assert r.step == step and r.feasible and r.improved


def test_a_vector_equals_itself_even_without_tolerance() -> None:
    a = np.array([0.3, 1.7])
    objs = (Objective("a", "min"), Objective("b", "max"))
    assert dominates_or_equals(a, a, objs, rtol=0.0)
    assert not dominates_or_equals(a + np.array([1e-12, 0.0]), a, objs, rtol=0.0)


def test_stages_start_where_the_stage_before_stopped() -> None:
    """Truth = model + 10 max(0, w0 - 0.3). Stage 1 from (0, 0) takes step 0.25 to (0.25,
    0.25), truth 1.125; stage 2 from there wins only at step 1/16, (0.296875, 0.296875),
    truth 0.98877; then `then` says no more. Iterations add up, each stage is reported."""
    extra = lambda W: 10 * np.maximum(0.0, W[:, 0] - 0.3)  # noqa: E731
    asked: list[tuple[list[float], bool]] = []

    def then(w: np.ndarray, feasible: bool):
        asked.append(([float(x) for x in w], feasible))
        return replace(bowl_nlp(w, exact_extra=extra), then=then) if len(asked) == 1 else None

    r = refine_stages(replace(bowl_nlp([0.0, 0.0], exact_extra=extra), then=then), MIN)
    assert asked[0][1] and asked[1][1]
    np.testing.assert_allclose(asked[0][0], [0.25, 0.25], atol=1e-6)
    np.testing.assert_allclose(asked[1][0], [0.296875, 0.296875], atol=1e-6)
    np.testing.assert_allclose(r.w, [0.296875, 0.296875], atol=1e-6)
    assert r.F[0] == pytest.approx(2 * 0.703125**2, abs=1e-5)
    assert r.improved and r.step == 0.0625
    assert [s["step"] for s in r.stages] == [0.25, 0.0625]
    assert r.iterations == sum(s["iterations"] for s in r.stages) > 0
    assert all(s["status"] == "Solve_Succeeded" for s in r.stages)


def test_one_stage_is_refine_itself() -> None:
    nlp = bowl_nlp([0.0, 0.0])
    staged, single = refine_stages(nlp, MIN), refine(nlp, MIN)
    assert staged.stages == () and staged.step == single.step == 1.0
    np.testing.assert_allclose(staged.w, single.w)
    assert staged.iterations == single.iterations


def test_a_stage_after_one_that_improved_nothing_keeps_the_improvement_flag() -> None:
    """Stage 1 reaches the optimum (improved); stage 2 from the optimum cannot improve: the
    whole is still improved."""
    stage2 = {}

    def then(w: np.ndarray, feasible: bool):
        if stage2:
            return None
        stage2["nlp"] = bowl_nlp(w)
        return replace(stage2["nlp"], then=then)

    r = refine_stages(replace(bowl_nlp([0.0, 0.0]), then=then), MIN)
    assert r.improved and len(r.stages) == 2
    np.testing.assert_allclose(r.w, [1.0, 1.0], atol=1e-6)


def test_a_kinds_own_ipopt_options_are_used() -> None:
    """`nlp.info["ipopt"]` overrides the defaults: with max_iter 0 IPOPT stops at the seed
    (and says so); the seed comes back unimproved."""
    nlp = replace(bowl_nlp([0.0, 0.0]), info={"ipopt": {"max_iter": 0}})
    r = refine(nlp, MIN, max_iter=200)
    assert r.iterations == 0 and r.status == "Maximum_Iterations_Exceeded"
    assert not r.improved
    np.testing.assert_array_equal(r.w, [0.0, 0.0])


def test_a_ctrl_c_stops_ipopt_at_its_next_iteration_and_the_seed_is_kept_or_beaten() -> None:
    """IPOPT is C++: without the iteration callback a requested stop is seen only when it
    ends. Requested before the solve, IPOPT stops at once and the refinement still never
    loses to its seed; not requested, the same NLP solves."""
    from sim.core import interrupt

    seed = [-4.0, 3.0]
    with interrupt.deferred():
        interrupt.request()
        try:
            stopped = refine(bowl_nlp(seed), MIN)
        finally:
            interrupt.discard()
    assert stopped.status == "User_Requested_Stop" and stopped.iterations <= 1
    assert stopped.F[0] <= (seed[0] - 1) ** 2 + (seed[1] - 1) ** 2
    assert refine(bowl_nlp(seed), MIN).status == "Solve_Succeeded"
