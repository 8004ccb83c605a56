"""Closure measures against hand-worked grasps on a 0.2 x 0.1 m rectangle."""

from __future__ import annotations

import numpy as np
import pytest

from sim.core import closure as gc
from sim.core import polygon as geometry
from sim.core.scenario import parse_scenario
from sim.kinds.grasp.problem import GraspProblem

C = np.zeros(2)
UP, DOWN, RIGHT, LEFT = (0, 1), (0, -1), (1, 0), (-1, 0)

# bottom, right, top, left edges: inward normals up, left, down, right
PINWHEEL = ([(0.05, -0.05), (0.1, -0.025), (-0.05, 0.05), (-0.1, 0.025)], [UP, LEFT, DOWN, RIGHT])
COLLINEAR_PAIRS = ([(0, -0.05), (0.1, 0), (0, 0.05), (-0.1, 0)], [UP, LEFT, DOWN, RIGHT])
ONE_SIDE = ([(-0.06, -0.05), (-0.02, -0.05), (0.02, -0.05), (0.06, -0.05)], [UP] * 4)
THREE_SIDES = ([(0.05, -0.05), (0.1, -0.025), (-0.05, 0.05), (0.08, 0.05)], [UP, LEFT, DOWN, DOWN])


def arr(grasp):
    P, N = grasp
    return np.array([P], float), np.array([N], float)


def form_closed(grasp) -> bool:
    P, N = arr(grasp)
    return bool(gc.closure_margin(gc.wrenches(P, N, C, 0.1))[0] < 0)


def test_pinwheel_is_in_form_closure() -> None:
    assert form_closed(PINWHEEL)
    P, N = arr(PINWHEEL)
    m = gc.moments(P, N, C)[0]
    np.testing.assert_allclose(m, [0.05, -0.025, 0.05, -0.025])
    assert gc.balance(m[None], 1e-9)[0] == 0  # two cw, two ccw
    assert gc.accessibility_angle(N)[0] == 0


@pytest.mark.parametrize("grasp", [COLLINEAR_PAIRS, ONE_SIDE, THREE_SIDES])
def test_open_grasps_are_not_in_form_closure(grasp) -> None:
    assert not form_closed(grasp)


def test_collinear_pairs_leave_rotation_free_but_block_translation() -> None:
    P, N = arr(COLLINEAR_PAIRS)
    assert gc.accessibility_angle(N)[0] == 0  # no translation escapes
    np.testing.assert_allclose(gc.moments(P, N, C), 0, atol=1e-15)  # nothing resists torque


def test_one_side_leaves_a_half_plane_of_escape() -> None:
    _, N = arr(ONE_SIDE)
    assert gc.accessibility_angle(N)[0] == pytest.approx(np.pi)


def test_angles_and_moment_sign() -> None:
    P, N = arr(PINWHEEL)
    theta = gc.force_line_angles(P, N, C)[0]
    np.testing.assert_allclose(theta[0], np.arctan2(0.05, 0.05))
    np.testing.assert_allclose(theta[1], np.arctan2(0.025, 0.1))


def test_force_closure_needs_friction() -> None:
    P = np.array([[(0.0, -0.05), (0.1, 0.02), (-0.1, 0.02)]])
    N = np.array([[UP, LEFT, RIGHT]], float)
    for mu, closed in ((0.5, True), (0.0, False)):
        E = gc.friction_edges(N, mu)
        W = gc.wrenches(np.repeat(P, 2, axis=1), E, C, 0.1)
        assert bool(gc.closure_margin(W)[0] < 0) is closed
    outline = geometry.as_polygon(geometry.rectangle(0.2, 0.1))
    area, centre = gc.cone_intersection(P, N, 0.5, outline, 1.0)
    assert area[0] > 0 and outline.contains(__import__("shapely").Point(centre[0]))


def test_problem_agrees_with_hand_cases() -> None:
    cfg = parse_scenario(
        "name: t\nkind: grasp\nobject: {shape: rectangle, width: 0.2, height: 0.1}\n"
        "closure: form\nboundary_points: 32\n",
        "t.yaml",
    )
    problem = GraspProblem(cfg)
    for grasp, ok in ((PINWHEEL, True), (COLLINEAR_PAIRS, False), (ONE_SIDE, False)):
        P, N = arr(grasp)
        ev = problem.evaluate_contacts(P, N)
        assert bool(ev.feasible[0]) is ok
        assert ev.F[0, 0] == pytest.approx(np.abs(gc.moments(P, N, C)).sum())


def test_boundary_samples_avoid_vertices_and_point_inwards() -> None:
    for verts in (
        geometry.rectangle(0.2, 0.1),
        geometry.star(5, 0.1, 0.045),
        geometry.ellipse(0.1, 0.05, 40),
    ):
        b = geometry.sample_boundary(verts, 64)
        assert b.n == 64
        d = np.linalg.norm(b.points[:, None] - verts[None], axis=-1).min(axis=1)
        assert d.min() > 1e-4
        outline = geometry.as_polygon(verts)
        inside = [
            outline.contains(__import__("shapely").Point(p + 1e-4 * n))
            for p, n in zip(b.points, b.normals, strict=True)
        ]
        assert all(inside)


def test_candidates_keep_a_fingertip_off_sharp_corners_but_not_off_round_ones() -> None:
    rect = geometry.rectangle(0.2, 0.1)
    b = geometry.sample_boundary(rect, 64, clearance=0.01)
    assert b.n == 64
    d = np.linalg.norm(b.points[:, None] - rect[None], axis=-1).min(axis=1)
    assert d.min() >= 0.01
    # a polygonised ellipse turns by at most ~18 degrees per vertex: no corner, all edges usable
    ell = geometry.ellipse(0.1, 0.05, 40)
    lo, hi = geometry.usable_span(ell, 0.01)
    assert np.all(lo == 0.0)
    assert np.allclose(hi, np.linalg.norm(np.roll(ell, -1, axis=0) - ell, axis=1))
    with pytest.raises(ValueError, match="corner clearance"):
        geometry.sample_boundary(rect, 64, clearance=0.2)


def test_contact_polygon_areas_are_per_grasp_in_a_batch() -> None:
    """A unit square and a right triangle (its fourth contact repeating a corner) in one
    batch: each row its own shoelace area, nothing mixed across rows."""
    square = [[1, 1], [2, 1], [2, 2], [1, 2]]
    triangle = [[0, 0], [2, 0], [0, 2], [0, 2]]
    P = np.array([square, triangle, square], float)
    np.testing.assert_allclose(gc.contact_polygon_area(P), [1.0, 2.0, 1.0])
