"""Each closure measure of `sim/grasp_closure.py` on cases small enough to work by hand."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

from sim.core import closure as gc
from sim.core import polygon as geometry

C = np.zeros(2)


def test_cross2_is_the_z_of_the_cross_product_and_broadcasts() -> None:
    assert gc.cross2(np.array([1.0, 0.0]), np.array([0.0, 1.0])) == 1.0
    assert gc.cross2(np.array([0.0, 1.0]), np.array([1.0, 0.0])) == -1.0
    a = np.array([[[2.0, 3.0], [1.0, 1.0]]])
    b = np.array([[[5.0, 7.0], [1.0, 1.0]]])
    np.testing.assert_array_equal(gc.cross2(a, b), [[2 * 7 - 3 * 5, 0.0]])


def test_moments_about_an_offset_centre() -> None:
    P = np.array([[[1.0, 0.0], [0.0, 2.0]]])
    N = np.array([[[0.0, 1.0], [1.0, 0.0]]])
    np.testing.assert_allclose(gc.moments(P, N, C), [[1.0, -2.0]])
    # about (1, 1): r = (0, -1) and (-1, 1)
    np.testing.assert_allclose(gc.moments(P, N, np.array([1.0, 1.0])), [[0.0, -1.0]])


def test_force_line_angles() -> None:
    """Angle between the normal and the line from the contact to c: 0 when the normal points
    at c, pi/2 across it, pi away from it; about an offset c as well."""
    P = np.array([[[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]]])
    N = np.array([[[-1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 1.0] / np.sqrt(2)]])
    np.testing.assert_allclose(gc.force_line_angles(P, N, C), [[0.0, np.pi / 2, np.pi, np.pi / 4]])
    # the same normals about c = (1, 2): the line to c points straight up
    np.testing.assert_allclose(
        gc.force_line_angles(P, N, np.array([1.0, 2.0])), [[np.pi / 2, 0.0, np.pi / 2, np.pi / 4]]
    )


def test_contact_polygon_area_is_the_shoelace_of_the_boundary_order() -> None:
    square = np.array([[[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]])
    assert gc.contact_polygon_area(square)[0] == pytest.approx(2.0)
    assert gc.contact_polygon_area(square[:, ::-1])[0] == pytest.approx(2.0)  # clockwise too
    tri = np.array([[[0.0, 0.0], [4.0, 0.0], [0.0, 3.0]]])
    assert gc.contact_polygon_area(tri)[0] == pytest.approx(6.0)
    line = np.array([[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]])
    assert gc.contact_polygon_area(line)[0] == pytest.approx(0.0)
    both = np.concatenate([square[:, :3], tri])
    np.testing.assert_allclose(gc.contact_polygon_area(both), [1.0, 6.0])


def test_min_pairwise_distance() -> None:
    P = np.array([[[0.0, 0.0], [3.0, 4.0], [3.0, 5.5]], [[0.0, 0.0], [0.0, 2.0], [10.0, 0.0]]])
    np.testing.assert_allclose(gc.min_pairwise_distance(P), [1.5, 2.0])


def test_largest_normal_gap_and_accessibility() -> None:
    def normals(*deg):
        a = np.radians(deg)
        return np.stack([np.cos(a), np.sin(a)], axis=-1)[None]

    three = normals(90, 210, 330)  # 120 degrees apart: every translation blocked
    assert gc.largest_normal_gap(three)[0] == pytest.approx(2 * np.pi / 3)
    assert gc.accessibility_angle(three)[0] == 0.0
    half = normals(0, 45, 90)  # all in one quadrant: 270 degrees free
    assert gc.largest_normal_gap(half)[0] == pytest.approx(1.5 * np.pi)
    assert gc.accessibility_angle(half)[0] == pytest.approx(0.5 * np.pi)
    # the wrap-around gap (from the last angle back to the first) counts too
    wrap = normals(-170, 170)
    assert gc.largest_normal_gap(wrap)[0] == pytest.approx(np.radians(340))
    unsorted = normals(200, 10, 100)
    assert gc.largest_normal_gap(unsorted)[0] == pytest.approx(np.radians(170))


def test_wrenches_stack_the_normal_and_the_scaled_moment() -> None:
    P = np.array([[[0.1, 0.0]]])
    N = np.array([[[0.0, 1.0]]])
    np.testing.assert_allclose(gc.wrenches(P, N, C, 0.05), [[[0.0, 1.0, 2.0]]])


def test_friction_edges_are_the_cone_sides_interleaved() -> None:
    N = np.array([[[0.0, 1.0], [1.0, 0.0]]])
    E = gc.friction_edges(N, 1.0)  # 45 degrees each side
    s = np.sqrt(0.5)
    np.testing.assert_allclose(E, [[[-s, s], [s, s], [s, s], [s, -s]]])
    np.testing.assert_allclose(
        gc.friction_edges(N, 0.0), [[[0, 1], [0, 1], [1, 0], [1, 0]]], atol=1e-15
    )
    half = gc.friction_edges(N[:, :1], 0.5)[0]
    assert np.arccos(np.clip(half[0] @ half[1], -1, 1)) == pytest.approx(2 * np.arctan(0.5))


def test_closure_margin_signs() -> None:
    """Six wrenches +-e1, +-e2, +-e3 positively span R^3: every candidate twist (e_i x e_j =
    +-e_k) meets the opposing wrench head on (margin -1); drop one and the twist along it
    escapes (margin 0)."""
    full = np.concatenate([np.eye(3), -np.eye(3)])[None]
    assert gc.closure_margin(full, tol=0.0)[0] == pytest.approx(-1.0)
    assert gc.closure_margin(full[:, :5], tol=0.0)[0] == pytest.approx(0.0, abs=1e-12)
    assert gc.closure_margin(full)[0] == pytest.approx(-1.0 + 1e-9, abs=1e-15)
    # all collinear: no independent pair, certainly not closure
    same = np.tile([[1.0, 0.0, 0.0]], (4, 1))[None]
    assert gc.closure_margin(same, tol=0.0)[0] == 1.0
    # a scaled wrench set has the same margin (wrenches are normalised)
    np.testing.assert_allclose(gc.closure_margin(3.0 * full), gc.closure_margin(full))
    both = np.concatenate([full, np.concatenate([np.eye(3), np.eye(3)])[None]])
    scores = gc.closure_margin(both, tol=0.0)
    assert scores[0] == pytest.approx(-1.0) and scores[1] >= 0  # all in one octant: open


def test_balance_counts_each_way_outside_the_tolerance() -> None:
    m = np.array([[0.5, -0.2, 0.3, 0.0], [0.5, 0.2, 0.3, -1e-12], [-1.0, -1.0, 1.0, 1.0]])
    np.testing.assert_array_equal(gc.balance(m, 1e-9), [1.0, 3.0, 0.0])
    assert gc.balance(m, 1e-9).dtype == float
    assert gc.balance(np.array([[0.1, -0.1]]), 0.1)[0] == 0.0  # on the tolerance: neither way


def test_cone_intersection_of_a_symmetric_triangle() -> None:
    """Fingers at the midpoints of the bottom and the two slanted sides of a triangle whose
    inward normals meet at its centroid: with friction the cones overlap in a region around
    the centroid; without friction (mu ~ 0) the cones are lines and the area vanishes."""
    tri = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(3) / 2]])
    mids = 0.5 * (tri + np.roll(tri, -1, axis=0))
    e = np.roll(tri, -1, axis=0) - tri
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    outline = shapely.Polygon(tri)
    area, centre = gc.cone_intersection(mids[None], n[None], 0.3, outline, 5.0)
    assert area[0] > 0
    np.testing.assert_allclose(centre[0], tri.mean(axis=0), atol=1e-9)  # by symmetry
    assert area[0] < outline.area
    wider, _ = gc.cone_intersection(mids[None], n[None], 0.6, outline, 5.0)
    assert wider[0] > area[0]
    thin, _ = gc.cone_intersection(mids[None], n[None], 1e-9, outline, 5.0)
    assert thin[0] < 1e-12


def test_cone_intersection_is_clipped_to_the_object() -> None:
    rect = geometry.as_polygon(geometry.rectangle(0.2, 0.1))
    P = np.array([[[0.0, -0.05], [0.0, 0.05]]])
    N = np.array([[[0.0, 1.0], [0.0, -1.0]]])
    # two opposed wide cones (mu = 10) cover nearly the whole rectangle, never more
    area, _ = gc.cone_intersection(P, N, 10.0, rect, 1.0)
    assert 0.85 * rect.area < area[0] <= rect.area + 1e-12
    # the same cones pointing away from each other meet nowhere inside: no centroid
    away, centre = gc.cone_intersection(P, -N, 0.3, rect, 1.0)
    assert away[0] == 0.0 and np.isnan(centre[0]).all()
    # a population of both: each row on its own
    both_area, both_centre = gc.cone_intersection(
        np.concatenate([P, P]), np.concatenate([N, -N]), 10.0, rect, 1.0
    )
    assert both_area[0] == pytest.approx(area[0]) and both_area[1] == 0.0
    assert np.isfinite(both_centre[0]).all() and np.isnan(both_centre[1]).all()
    np.testing.assert_allclose(both_centre[0], [0.0, 0.0], atol=1e-12)  # symmetric about 0


def test_positive_null_vector() -> None:
    full = np.concatenate([np.eye(3), -np.eye(3)]).T  # 3 x 6
    lam = gc.positive_null_vector(full)
    assert lam is not None and np.all(lam >= 1 - 1e-9)
    np.testing.assert_allclose(full @ lam, 0.0, atol=1e-9)
    assert lam.sum() == pytest.approx(6.0)  # the LP minimises the sum: all ones
    assert gc.positive_null_vector(np.eye(3)) is None  # three independent: no balance
    big = np.array([[1.0, -1e-6]])  # balanced only by lam_2 = 1e6 lam_1: capped at 1000
    capped = gc.positive_null_vector(big)
    assert capped is not None and capped.max() == 1e3


def test_closure_margin_agrees_with_the_lp_on_random_wrench_sets() -> None:
    """Generic wrench sets (not the unit vectors above): the margin is negative exactly when
    the LP finds lam >= 1 with W lam = 0 (a positive span of R^3)."""
    rng = np.random.default_rng(7)
    W = rng.normal(size=(300, 5, 3))
    margin = gc.closure_margin(W)
    lp = np.array([gc.positive_null_vector(w.T) is not None for w in W])
    assert 30 < lp.sum() < 270  # both verdicts occur
    np.testing.assert_array_equal(margin < 0, lp)


def test_closure_margin_of_a_regular_tetrahedron() -> None:
    """Four wrenches at the corners of a regular tetrahedron: in closure, with the same margin,
    -sqrt(2/3), in any orientation and at any length (candidates and wrenches are scaled to
    unit length before they are compared)."""
    corners = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3)
    c, s = np.cos(0.7), np.sin(0.7)
    about_z = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    about_x = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    turned = corners @ (about_z @ about_x).T
    W = np.stack([corners, turned, 2.0 * turned])
    np.testing.assert_allclose(gc.closure_margin(W, tol=0.0), -np.sqrt(2 / 3), rtol=1e-9)
