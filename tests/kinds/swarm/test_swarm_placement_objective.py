"""The swarm placement objective of lecture 20 against placements worked by hand:

    f = ((|M_cw| + |M_ccw|) / N^k) * 1 / (|N_cw - N_ccw| + eps)

on the 0.6 m x 0.4 m rectangle centred at the origin, inward unit normals, robots of radius
0.1 m. A unit force along the inward normal n at p has the moment m = p_x n_y - p_y n_x."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from sim.core import closure as gc
from sim.core.scenario import parse_scenario
from sim.kinds.swarm.placement import SwarmPlacementProblem, candidates, most_that_fit, places_json

SCENARIO = """\
name: t
kind: swarm_capture
object:
  shape: {{shape: rectangle, width: {w}, height: {h}}}
robots: {{min: 3, max: {most}, radius: 0.1}}
placement: {{k: {k}, eps: 0.1}}
"""

UP, DOWN, LEFT, RIGHT = (0.0, 1.0), (0.0, -1.0), (-1.0, 0.0), (1.0, 0.0)
# bottom, right, top, left: moments +0.15, -0.1, +0.15, -0.1 (two each way)
PINWHEEL = [((0.15, -0.2), UP), ((0.3, -0.1), LEFT), ((-0.15, 0.2), DOWN), ((-0.3, 0.1), RIGHT)]
# the right-hand robot moved up: +0.1, so three turn the object counter-clockwise
LOPSIDED = [PINWHEEL[0], ((0.3, 0.1), LEFT), PINWHEEL[2], PINWHEEL[3]]
# the pinwheel and two more: bottom at x = -0.15 (m = -0.15), top at x = -0.05 (m = +0.05)
SIX = [*PINWHEEL, ((-0.15, -0.2), UP), ((-0.05, 0.2), DOWN)]
# the pinwheel and one through the centre (m = 0): counts in N, turns nothing
FIVE = [*PINWHEEL, ((0.0, -0.2), UP)]


def problem(k: float = 2.0, w: float = 0.6, h: float = 0.4, most: int = 8):
    cfg = parse_scenario(SCENARIO.format(k=k, w=w, h=h, most=most), "t.yaml")
    return SwarmPlacementProblem(cfg)


def arrays(*placements):
    P = np.array([[p for p, _ in pl] for pl in placements], float)
    N = np.array([[n for _, n in pl] for pl in placements], float)
    return P, N


def test_the_hand_worked_moments() -> None:
    P, N = arrays(PINWHEEL, LOPSIDED)
    np.testing.assert_allclose(
        gc.moments(P, N, np.zeros(2)), [[0.15, -0.1, 0.15, -0.1], [0.15, 0.1, 0.15, -0.1]]
    )


def test_balanced_pinwheel() -> None:
    # |M_cw| + |M_ccw| = 0.2 + 0.3 = 0.5, N^k = 16, balance 0: f = 0.5 / 16 / 0.1
    assert problem().quality(*arrays(PINWHEEL))[0] == pytest.approx(0.3125, rel=1e-12)


def test_an_unbalanced_placement_pays_for_it() -> None:
    # 0.15 + 0.1 + 0.15 + 0.1 = 0.5 again, but |N_cw - N_ccw| = |1 - 3| = 2: f = 0.5/16/2.1
    f = problem().quality(*arrays(LOPSIDED))[0]
    assert f == pytest.approx(0.5 / 16 / 2.1, rel=1e-12)
    assert f < problem().quality(*arrays(PINWHEEL))[0] / 20


def test_the_clockwise_moments_count_by_their_size() -> None:
    """A placement whose clockwise moments grow scores higher, as much as if they were
    counter-clockwise: only magnitudes enter the sum."""
    P, N = arrays(PINWHEEL)
    base = problem().quality(P, N)[0]
    P2 = P.copy()
    P2[0, 1, 1] = -0.15  # right-hand robot lower: m -0.1 -> -0.15
    P3 = P.copy()
    P3[0, 0, 0] = 0.2  # bottom robot further right: m +0.15 -> +0.2
    up_cw, up_ccw = problem().quality(P2, N)[0], problem().quality(P3, N)[0]
    assert up_cw == pytest.approx(base + 0.05 / 16 / 0.1, rel=1e-12)
    assert up_ccw == pytest.approx(up_cw, rel=1e-12)


@pytest.mark.parametrize("k", [0.0, 1.0, 2.0, 3.0])
def test_the_size_penalty_is_n_to_the_k(k: float) -> None:
    """Four robots (pinwheel) and six (0.35 each way, balanced) at every k: f4 = 0.5/4^k/0.1,
    f6 = 0.7/6^k/0.1, so their ratio is (0.5/0.7) (6/4)^k."""
    p = problem(k=k)
    f4 = p.quality(*arrays(PINWHEEL))[0]
    f6 = p.quality(*arrays(SIX))[0]
    assert f4 == pytest.approx(0.5 / 4**k / 0.1, rel=1e-12)
    assert f6 == pytest.approx(0.7 / 6**k / 0.1, rel=1e-12)
    # four beat six once 1.5^k > 1.4, i.e. k > 0.83: the lecture's k = 2 settles on four
    assert (f4 > f6) is (k > np.log(1.4) / np.log(1.5))


def test_a_robot_through_the_centre_counts_in_n_but_turns_nothing() -> None:
    # sum 0.5, N = 5, N_cw = N_ccw = 2: f = 0.5 / 25 / 0.1
    assert problem().quality(*arrays(FIVE))[0] == pytest.approx(0.2, rel=1e-12)


def test_moments_within_the_tolerance_are_neither_way() -> None:
    """A moment of 1e-7 N m is below the tolerance (1e-6 x the circumradius, 0.36 um): it is
    left out of the sum and of the balance."""
    nearly = [*PINWHEEL, ((1e-7, -0.2), UP)]
    f = problem().quality(*arrays(nearly))[0]
    assert f == pytest.approx(0.5 / 25 / 0.1, rel=1e-12)
    beyond = [*PINWHEEL, ((1e-5, -0.2), UP)]  # 1e-5 > tol: a third counter-clockwise robot
    assert problem().quality(*arrays(beyond))[0] == pytest.approx(
        (0.5 + 1e-5) / 25 / 1.1, rel=1e-12
    )


def test_violations_spacing_and_closure() -> None:
    p = problem()
    P, N = arrays(PINWHEEL, LOPSIDED)
    G = p.violations(P, N)
    # robot centres 0.1 m outside the contacts; nearest pair bottom/right: (0.25, 0.2) apart
    gap = 2 * 0.1 + 0.02
    assert G[0, 0] == pytest.approx(gap - np.hypot(0.25, 0.2), rel=1e-12)
    assert G[0, 1] < 0  # the pinwheel is in form closure (with the margin)
    assert G[1, 1] > 0  # three turning one way and one the other cannot resist a turn
    W = gc.wrenches(P, N, np.zeros(2), p.scale)
    np.testing.assert_allclose(G[:, 1], gc.closure_margin(W) + 0.02)
    crowded = [*PINWHEEL[:3], ((0.25, -0.2), UP)]  # 0.1 m from the first: discs overlap
    Gc = p.violations(*arrays(crowded))
    assert Gc[0, 0] == pytest.approx(gap - 0.1, rel=1e-12)


def test_evaluate_groups_rows_by_size_and_fails_tiny_swarms() -> None:
    p = problem()
    b = p.boundary
    rng = np.random.default_rng(0)
    X = np.zeros((12, p.n_var), bool)
    sizes = [0, 1, 2, 3, 4, 5, 3, 4, 6, 2, 8, 1]
    for row, n in zip(X, sizes, strict=True):
        row[rng.choice(p.n_var, n, replace=False)] = True
    ev = p.evaluate(X)
    assert ev.F.shape == (12, 1) and ev.G.shape == (12, 2)
    for i, n in enumerate(sizes):
        if n < 2:
            assert ev.F[i, 0] == 0.0 and (ev.G[i] == 1.0).all()
            continue
        idx = np.flatnonzero(X[i])
        one = p.evaluate_places(b.points[idx][None], b.normals[idx][None])
        assert ev.F[i, 0] == pytest.approx(one.F[0, 0], rel=1e-12)
        np.testing.assert_allclose(ev.G[i], one.G[0], rtol=1e-12)
        assert one.F[0, 0] == pytest.approx(p.quality(b.points[idx][None], b.normals[idx][None])[0])


def test_problem_reads_its_config() -> None:
    p = problem(k=3.0)
    assert p.k == 3.0 and p.eps == 0.1 and p.radius == 0.1
    assert p.ones_range == (3, 8) and p.n_var == p.boundary.n
    assert p.scale == pytest.approx(np.hypot(0.3, 0.2))
    assert p.min_gap == pytest.approx(0.22) and p.margin == 0.02
    assert p.moment_tol == pytest.approx(1e-6 * np.hypot(0.3, 0.2))
    assert [o.sense for o in p.objectives] == ["max"] and p.constraints == ("spacing", "closure")


def test_decode_gives_the_places_and_where_the_robots_stand() -> None:
    p = problem()
    x = np.zeros(p.n_var, bool)
    x[[0, 5, 9]] = True
    d = p.decode(x)
    assert d["candidates"] == [0, 5, 9] and d["robots"]["count"] == 3
    for i, place in zip([0, 5, 9], d["robots"]["places"], strict=True):
        pt, n = p.boundary.points[i], p.boundary.normals[i]
        np.testing.assert_allclose(place["point"], pt)
        np.testing.assert_allclose(place["normal"], n)
        np.testing.assert_allclose(place["centre"], pt - 0.1 * n)  # touching from outside
        np.testing.assert_allclose(place["standby"], pt - 0.4 * n)  # 0.3 m margin further out


def test_places_json_is_plain_floats() -> None:
    out = places_json(np.array([[1.0, 2.0]]), np.array([[0.0, 1.0]]), 0.5, 1.0)
    assert out == {
        "robots": {
            "count": 1,
            "places": [
                {
                    "point": [1.0, 2.0],
                    "normal": [0.0, 1.0],
                    "centre": [1.0, 1.5],
                    "standby": [1.0, 0.5],
                }
            ],
        }
    }
    assert all(type(v) is float for v in out["robots"]["places"][0]["centre"])


def test_candidates_keep_off_the_corners() -> None:
    p = problem()
    verts = p.vertices
    d = np.linalg.norm(p.boundary.points[:, None] - verts[None], axis=-1).min(axis=1)
    assert d.min() >= 0.05  # placement.corner_clearance
    # every candidate lies on the outline, its normal is an inward unit normal of its edge
    x, y = np.abs(p.boundary.points).T
    assert np.all(np.isclose(x, 0.3) | np.isclose(y, 0.2))
    np.testing.assert_allclose(np.linalg.norm(p.boundary.normals, axis=1), 1.0)


def test_candidates_in_a_notch_too_narrow_for_a_disc_are_dropped() -> None:
    """A U shape with a 0.15 m slot: a 0.1 m-radius disc (0.2 m wide) cannot get into it, so no
    place on the slot's floor or inner walls survives, while the outer edges keep theirs."""
    from sim.kinds.swarm.config import PlacementConfig

    u = np.array(
        [
            [-0.4, -0.3],
            [0.4, -0.3],
            [0.4, 0.3],
            [0.075, 0.3],
            [0.075, -0.1],
            [-0.075, -0.1],
            [-0.075, 0.3],
            [-0.4, 0.3],
        ]
    )
    b = candidates(u, PlacementConfig(boundary_points=200), 0.1)
    inside_slot = (np.abs(b.points[:, 0]) <= 0.075 + 1e-9) & (b.points[:, 1] > -0.1 - 1e-9)
    assert b.n > 50 and not inside_slot.any()
    wide = candidates(u, PlacementConfig(boundary_points=200), 0.01)  # small discs fit
    slot = (np.abs(wide.points[:, 0]) <= 0.075 + 1e-9) & (wide.points[:, 1] > -0.1 - 1e-9)
    assert slot.any()


def test_most_that_fit_one_per_edge_of_a_small_square() -> None:
    """A 0.3 m square with 0.05 m corner clearance leaves 0.2 m per edge, less than the 0.22 m
    two discs need side by side: one robot per edge, four in all."""
    p = problem(w=0.3, h=0.3, most=4)
    assert most_that_fit(p.vertices, p.config.placement, 0.1) == 4
    assert most_that_fit(problem().vertices, p.config.placement, 0.1) > 4


def test_the_smooth_twin_agrees_with_the_exact_objective_at_the_seed() -> None:
    """The refinement NLP's objective, evaluated at its start, equals the exact f of the GA
    solution it starts from (places away from corners are not moved by the clipping)."""
    p = problem()
    b = p.boundary
    pts = [pt for pt, _ in PINWHEEL]
    idx = [int(np.argmin(np.linalg.norm(b.points - np.array(q), axis=1))) for q in pts]
    x = np.zeros(p.n_var, bool)
    x[idx] = True
    nlp = p.refinement(x)
    f0 = float(ca.Function("f", [nlp.w], [nlp.objectives[0]])(nlp.w0))
    exact = p.evaluate(x[None]).F[0, 0]
    assert f0 == pytest.approx(exact, rel=1e-9)
    np.testing.assert_allclose(nlp.exact(nlp.w0[None]).F[0, 0], exact, rtol=1e-9)
    decoded = nlp.decode(nlp.w0)
    np.testing.assert_allclose(
        [q["point"] for q in decoded["robots"]["places"]], b.points[np.sort(idx)], atol=1e-12
    )
    g = np.asarray(ca.Function("g", [nlp.w], [nlp.g])(nlp.w0)).ravel()
    assert np.all(g >= nlp.lbg - 1e-9) and np.all(g <= nlp.ubg + 1e-9)  # the seed is feasible
    assert p.refinement(np.eye(p.n_var, dtype=bool)[0]) is None  # one robot: nothing to refine


def test_the_refinement_nlp_constraints_at_the_seed() -> None:
    """The pinwheel's NLP: four moment signs kept (g = |m| >= 2 tol), six disc spacings
    (squared centre distances >= 0.22^2), W lam = 0 and a non-degenerate W W^T; the arc
    positions within their edges and the multipliers in [1, 1000]."""
    p = problem()
    b = p.boundary
    idx = [int(np.argmin(np.linalg.norm(b.points - np.array(q), axis=1))) for q, _ in PINWHEEL]
    x = np.zeros(p.n_var, bool)
    x[idx] = True
    nlp = p.refinement(x)
    order = np.argsort(idx)  # the NLP takes the places in candidate order
    P = b.points[np.sort(idx)]
    N = b.normals[np.sort(idx)]
    m = gc.moments(P[None], N[None], np.zeros(2))[0]
    g = np.asarray(ca.Function("g", [nlp.w], [nlp.g])(nlp.w0)).ravel()
    assert len(g) == 4 + 6 + 3 + 1 == len(nlp.lbg) == len(nlp.ubg)
    np.testing.assert_allclose(g[:4], np.abs(m), rtol=1e-9)
    np.testing.assert_allclose(nlp.lbg[:4], 2 * p.moment_tol)
    C = P - 0.1 * N
    pairs = [(i, j) for i in range(4) for j in range(i + 1, 4)]
    np.testing.assert_allclose(g[4:10], [np.sum((C[i] - C[j]) ** 2) for i, j in pairs], rtol=1e-9)
    np.testing.assert_allclose(nlp.lbg[4:10], 0.22**2)
    assert np.all(np.isinf(nlp.ubg[:10]))
    np.testing.assert_allclose(g[10:13], 0.0, atol=1e-9)  # the seed's multipliers balance W
    assert np.all(nlp.lbg[10:13] == 0.0) and np.all(nlp.ubg[10:13] == 0.0)
    W = np.column_stack([np.append(N[i], m[i] / p.scale) for i in range(4)])
    assert g[13] == pytest.approx(np.linalg.det(W @ W.T), rel=1e-9)
    assert nlp.lbg[13] == pytest.approx(0.5 * g[13], rel=1e-9) and np.isinf(nlp.ubg[13])
    lam0 = nlp.w0[4:]
    np.testing.assert_allclose(W @ lam0, 0.0, atol=1e-9)
    assert np.all(nlp.lbw[4:] == 1.0) and np.all(nlp.ubw[4:] == 1e3)
    assert np.all(nlp.lbw[:4] == 0.05) and np.all(nlp.ubw[:4] > nlp.w0[:4])
    assert nlp.w0.shape == (8,) and order.shape == (4,)


def test_refinement_of_the_pinwheel_improves_and_stays_exact() -> None:
    from optim.refine import refine

    p = problem()
    b = p.boundary
    idx = [int(np.argmin(np.linalg.norm(b.points - np.array(q), axis=1))) for q, _ in PINWHEEL]
    x = np.zeros(p.n_var, bool)
    x[idx] = True
    seed = p.evaluate(x[None])
    r = refine(p.refinement(x), p.objectives)
    assert r.feasible and r.F[0] >= seed.F[0, 0] and r.improved
    # the refined places, evaluated from their decoded form, give the reported objective
    P = np.array([[q["point"] for q in r.decoded["robots"]["places"]]])
    N = np.array([[q["normal"] for q in r.decoded["robots"]["places"]]])
    assert p.quality(P, N)[0] == pytest.approx(r.F[0], rel=1e-9)
    assert (p.violations(P, N) <= 1e-9).all()
