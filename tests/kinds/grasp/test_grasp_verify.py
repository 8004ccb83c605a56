"""Exudyn verification of planar grasps (real Exudyn runs, ~50 ms each)."""

from __future__ import annotations

import time
from functools import cache

import numpy as np
import pytest

import sim.kinds.grasp.verify as gv
from sim.core.polygon import area_and_polar_moment
from sim.core.transforms import cross2
from sim.kinds.grasp.verify import (
    GROUND_DAMPING_TIME,
    VerifyResult,
    VerifySettings,
    verify_grasp,
)

# ------------------------------------------------------------------------------- geometry

RECT = np.array([[-0.1, -0.05], [0.1, -0.05], [0.1, 0.05], [-0.1, 0.05]])  # 0.2 x 0.1, CCW
ORIGIN = np.zeros(2)
N_BOTTOM, N_TOP, N_LEFT, N_RIGHT = (0.0, 1.0), (0.0, -1.0), (1.0, 0.0), (-1.0, 0.0)

PINWHEEL_P = np.array([[0.05, -0.05], [-0.05, 0.05], [-0.1, 0.025], [0.1, -0.025]])
PINWHEEL_N = np.array([N_BOTTOM, N_TOP, N_LEFT, N_RIGHT])
COLLINEAR_P = np.array([[0.0, -0.05], [0.0, 0.05], [-0.1, 0.0], [0.1, 0.0]])
BOTTOM_P = np.array([[-0.08, -0.05], [-0.03, -0.05], [0.03, -0.05], [0.08, -0.05]])
BOTTOM_N = np.tile(N_BOTTOM, (4, 1))

# equilateral triangle, side 0.2 m, one finger at the middle of each edge (frictional force
# closure: the normals meet at the centroid and the friction cones, mu = 0.5, resist torque)
_A = 0.2
TRI = np.array([[0.0, 0.0], [_A, 0.0], [_A / 2, _A * np.sqrt(3) / 2]]) + np.array([0.3, -0.1])
TRI_C = TRI.mean(axis=0)  # centroid away from the origin on purpose
TRI_P = 0.5 * (TRI + np.roll(TRI, -1, axis=0))
_E = np.roll(TRI, -1, axis=0) - TRI
TRI_N = np.stack([-_E[:, 1], _E[:, 0]], axis=1) / _A  # inward (left of a CCW edge)

# disturbances scaled to the object: torque = force x a lever of the object's size
RECT_S = VerifySettings(force=1.0, torque=0.1)  # lever 0.1 m = half the long side
TRI_S = VerifySettings(force=1.0, torque=0.05)  # lever 0.05 m ~ the inradius (0.058 m)


@cache
def run(name: str) -> tuple[VerifyResult, float]:
    """Cached runs (result, wall time of the call)."""
    cases = {
        "pinwheel": (RECT, ORIGIN, PINWHEEL_P, PINWHEEL_N, None, RECT_S),
        "collinear": (RECT, ORIGIN, COLLINEAR_P, PINWHEEL_N, None, RECT_S),
        "bottom": (RECT, ORIGIN, BOTTOM_P, BOTTOM_N, None, RECT_S),
        "tri_mu05": (TRI, TRI_C, TRI_P, TRI_N, 0.5, TRI_S),
        "tri_mu0": (TRI, TRI_C, TRI_P, TRI_N, 0.0, TRI_S),
    }
    args = cases[name]
    t0 = time.perf_counter()
    res = verify_grasp(*args)
    return res, time.perf_counter() - t0


def hold_mask(res: VerifyResult, s: VerifySettings, kind: str) -> np.ndarray:
    """Samples where the disturbance force (kind='force') or torque is at its full value."""
    if kind == "force":
        return np.isclose(np.linalg.norm(res.wrench[:, :2], axis=1), s.force, rtol=1e-9)
    return np.isclose(np.abs(res.wrench[:, 2]), s.torque, rtol=1e-9)


# ------------------------------------------------------------------------------- verdicts


def test_pinwheel_form_closure_passes():
    res, _ = run("pinwheel")
    assert res.passed
    # stiff contacts: ~F/(2k) = 5e-5 m, far inside the tolerances
    assert res.max_displacement < 0.1 * RECT_S.disp_tol
    assert res.max_rotation < 0.1 * RECT_S.rot_tol
    assert res.max_displacement > 0.0  # it was actually loaded


def test_collinear_pairs_through_centroid_fail_in_rotation():
    res, _ = run("collinear")
    assert not res.passed
    # translation is held as well as by the pinwheel, the failure is the torque phases
    assert res.max_displacement < 0.1 * RECT_S.disp_tol
    assert res.max_rotation > 1.5 * RECT_S.rot_tol
    rotating = np.abs(res.pose[:, 2]) > RECT_S.rot_tol
    assert np.all(np.abs(res.wrench[rotating, 2]) > 0.0)


def test_all_fingers_on_bottom_edge_fail():
    res, _ = run("bottom")
    assert not res.passed
    assert res.max_displacement > 5 * RECT_S.disp_tol  # it slides away
    # but bounded: the light ground damping caps the drift speed at F*tau/m
    v = np.diff(res.pose[:, :2], axis=0) / np.diff(res.t)[:, None]
    v_cap = RECT_S.force * GROUND_DAMPING_TIME / RECT_S.mass
    assert np.max(np.linalg.norm(v, axis=1)) < 1.2 * v_cap
    assert np.all(np.isfinite(res.pose))


def test_friction_force_closure_passes_and_frictionless_fails():
    with_friction, _ = run("tri_mu05")
    frictionless, _ = run("tri_mu0")
    assert with_friction.passed
    assert with_friction.max_rotation < 0.2 * TRI_S.rot_tol
    assert not frictionless.passed
    assert frictionless.max_rotation > 1.5 * TRI_S.rot_tol
    # both hold against pure forces; friction is what resists the torque
    assert frictionless.max_displacement < 0.1 * TRI_S.disp_tol


# ------------------------------------------------------------------------------- physics


@pytest.mark.parametrize(("name", "s"), [("pinwheel", RECT_S), ("tri_mu05", TRI_S)])
def test_contact_forces_balance_applied_wrench_in_hold_phases(name, s):
    res, _ = run(name)
    hold = hold_mask(res, s, "force")
    assert hold.sum() >= s.directions * 5  # several samples per hold
    f_sum = res.contact_forces[hold].sum(axis=1)
    err = np.linalg.norm(f_sum + res.wrench[hold, :2], axis=1)
    assert np.max(err) <= 0.1 * s.force
    # torque holds: the moment of the finger forces about the (moved) centroid balances tau
    # (the finger points lie on the force lines up to the tiny rotation). Checked in the second
    # half of the hold: under +T the pinwheel's top and bottom fingers lift off and the object
    # rings on the left/right pair alone (period ~80 ms, damping ratio ~0.2) after the ramp.
    late = np.mod(res.t / s.phase_s, 1.0) >= 0.5
    hold_t = hold_mask(res, s, "torque") & late
    assert hold_t.sum() >= 10
    pts = {"pinwheel": PINWHEEL_P - ORIGIN, "tri_mu05": TRI_P - TRI_C}[name]
    arm = pts[None] - res.pose[hold_t, None, :2]
    f = res.contact_forces[hold_t]
    tau = np.sum(arm[..., 0] * f[..., 1] - arm[..., 1] * f[..., 0], axis=1)
    assert np.max(np.abs(tau + res.wrench[hold_t, 2])) <= 0.1 * s.torque


def test_newtons_law_with_reported_contact_forces():
    """m*a = sum of finger forces + disturbance - ground damping, sampled at every step.

    This checks that the per-finger forces (recomputed from the stored state) are the forces
    Exudyn actually applied, and that the run is a physical one, not just a solver "ok"."""
    s = VerifySettings(torque=0.1, output_period=1e-3)
    res = verify_grasp(RECT, ORIGIN, PINWHEEL_P, PINWHEEL_N, None, s)
    h = np.diff(res.t)
    assert np.allclose(h, 1e-3)
    q = res.pose
    acc = (q[2:] - 2 * q[1:-1] + q[:-2]) / 1e-6
    vel = (q[2:] - q[:-2]) / 2e-3
    f = (
        res.contact_forces[1:-1].sum(axis=1)
        + res.wrench[1:-1, :2]
        - s.mass / GROUND_DAMPING_TIME * vel[:, :2]
    )
    resid = s.mass * acc[:, :2] - f
    assert np.max(np.abs(resid)) < 0.02 * s.force
    # and the contact forces are really doing something here
    assert np.max(np.linalg.norm(res.contact_forces, axis=2)) > 0.5 * s.force


def test_preload_is_balanced_and_object_rests():
    res, _ = run("pinwheel")
    f0 = res.contact_forces[0]
    # squeeze: every finger pushes inward, the largest with `preload` (= force), all balanced
    normal = np.sum(f0 * PINWHEEL_N, axis=1)
    assert np.all(normal > 0.1)
    assert np.isclose(normal.max(), RECT_S.force, rtol=1e-3)
    assert np.linalg.norm(f0.sum(axis=0)) < 1e-6
    tau0 = np.sum(PINWHEEL_P[:, 0] * f0[:, 1] - PINWHEEL_P[:, 1] * f0[:, 0])
    assert abs(tau0) < 1e-8
    assert np.allclose(res.pose[0], 0.0)
    # no preload possible with all fingers on one side: they just touch
    bottom, _ = run("bottom")
    assert np.allclose(bottom.contact_forces[0], 0.0, atol=1e-9)


def test_result_layout_and_wrench_sequence():
    res, _ = run("tri_mu05")
    s = TRI_S
    n_t = len(res.t)
    t_end = (s.directions + 2) * s.phase_s
    assert res.t[0] == 0.0 and np.isclose(res.t[-1], t_end)
    assert np.allclose(np.diff(res.t), s.output_period)
    assert res.pose.shape == (n_t, 3)
    assert res.contact_forces.shape == (n_t, 3, 2)
    assert res.wrench.shape == (n_t, 3)
    assert np.isclose(res.max_displacement, np.max(np.linalg.norm(res.pose[:, :2], axis=1)))
    assert np.isclose(res.max_rotation, np.max(np.abs(res.pose[:, 2])))
    # forces in `directions` equally spaced directions, then +T and -T, one per phase
    mid = (np.arange(s.directions + 2) + 0.5) * s.phase_s
    idx = np.searchsorted(res.t, mid - 1e-9)
    w = res.wrench[idx]
    ang = np.arctan2(w[: s.directions, 1], w[: s.directions, 0])
    assert np.allclose(np.mod(np.diff(ang), 2 * np.pi), 2 * np.pi / s.directions)
    assert np.allclose(np.linalg.norm(w[: s.directions, :2], axis=1), s.force)
    assert np.allclose(w[s.directions :, 2], [s.torque, -s.torque])
    assert np.allclose(w[s.directions :, :2], 0.0)
    # each phase starts and ends unloaded
    starts = np.searchsorted(res.t, np.arange(s.directions + 3) * s.phase_s - 1e-9)
    assert np.allclose(res.wrench[starts[starts < n_t]], 0.0, atol=1e-12)


def test_deterministic():
    a, _ = run("tri_mu05")
    b = verify_grasp(TRI, TRI_C, TRI_P, TRI_N, 0.5, TRI_S)
    assert np.array_equal(a.pose, b.pose)
    assert np.array_equal(a.contact_forces, b.contact_forces)


def test_default_inertia_is_the_polygon_one():
    area, j = area_and_polar_moment(RECT)
    assert np.isclose(area, 0.02)
    assert np.isclose(j / area, (0.2**2 + 0.1**2) / 12)
    # and an explicit inertia is used: a much larger one rotates the open grasp less
    s_heavy = VerifySettings(torque=0.1, inertia=1.0)
    heavy = verify_grasp(RECT, ORIGIN, BOTTOM_P, BOTTOM_N, None, s_heavy)
    light, _ = run("bottom")
    assert heavy.max_rotation < 0.5 * light.max_rotation


@pytest.mark.parametrize(
    ("vertices", "points", "normals", "match"),
    [
        (RECT[::-1], PINWHEEL_P, PINWHEEL_N, "counter-clockwise"),
        (RECT, PINWHEEL_P, -PINWHEEL_N, "normal must point into"),  # fingers inside the object
        (RECT, PINWHEEL_P + np.array([0.0, 0.01]), PINWHEEL_N, "on the boundary"),
        (RECT, PINWHEEL_P[:, :1], PINWHEEL_N, "shape"),
    ],
)
def test_bad_input_is_rejected(vertices, points, normals, match):
    with pytest.raises(ValueError, match=match):
        verify_grasp(vertices, ORIGIN, points, normals, None)


def test_fingers_in_a_concave_notch_are_accepted():
    """Near the inner corner of an L the default finger sphere would hit the other edge; it is
    made smaller instead of rejecting the grasp, and the squeeze still balances."""
    ell = np.array([[0, 0], [0.2, 0], [0.2, 0.05], [0.05, 0.05], [0.05, 0.2], [0, 0.2]], float)
    # symmetric about y = x: a 0.2 x 0.05 bar (centroid x 0.1) plus a 0.05 x 0.15 bar (x 0.025)
    c = np.full(2, (0.01 * 0.1 + 0.0075 * 0.025) / 0.0175)
    pts = np.array([[0.052, 0.05], [0.05, 0.053], [0.1, 0.0], [0.0, 0.1]])
    nrm = np.array([[0, -1], [-1, 0], [0, 1], [1, 0]], float)
    res = verify_grasp(ell, c, pts, nrm, None, VerifySettings(torque=0.05))
    f0 = res.contact_forces[0]
    assert np.all(np.sum(f0 * nrm, axis=1) > 0.5)
    assert np.linalg.norm(f0.sum(axis=0)) < 1e-6
    assert res.passed


def test_frictional_squeeze_stays_inside_the_cones_and_balances():
    # three fingers whose normals do not meet in one point: no normal-only squeeze exists,
    # but one with tangential parts inside the friction cones does
    p = np.array([[0.0, -0.05], [0.06, 0.03], [-0.06, 0.02]])
    n = np.array([[0.2, 1.0], [-1.0, -0.3], [1.0, -0.5]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert not np.any(gv._balanced_preload(p, n, 0.1, mu=0.0))
    cone = 0.5
    w = gv._balanced_preload(p, n, 0.1, mu=0.8, cone=cone)
    assert w.max() == pytest.approx(1.0) and w.min() > 0.0
    # recover the tangential parts: the equilibrium is linear in them once w is fixed
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    a_t = np.vstack([t.T, cross2(p, t) / 0.1])
    rhs = -np.vstack([n.T, cross2(p, n) / 0.1]) @ w
    tang = np.linalg.solve(a_t, rhs)
    assert np.all(np.abs(tang) <= cone * 0.8 * w + 1e-9)


def _scenario_check(points: np.ndarray, normals: np.ndarray) -> dict:
    """The check exactly as `cosim run` applies it, with the scenario's settings."""
    from pathlib import Path

    from sim.core.scenario import load_scenario
    from sim.kinds.grasp.kind import GraspKind

    root = Path(__file__).resolve().parents[3]
    kind = GraspKind(load_scenario(root / "scenarios/grasp_form_rectangle.yaml"))
    solution = {
        "contacts": [
            {"point": p.tolist(), "normal": list(n)} for p, n in zip(points, normals, strict=True)
        ]
    }
    return kind.simulate(solution, 0, 0.0).summary


def test_the_run_check_passes_a_closed_grasp_and_fails_an_open_one():
    assert _scenario_check(PINWHEEL_P, PINWHEEL_N)["passed"]
    open_grasp = _scenario_check(BOTTOM_P, BOTTOM_N)
    assert not open_grasp["passed"]
    assert open_grasp["max_displacement"] > 10 * open_grasp["disp_tol"]
