"""Terrain maps and the potential field: lookups, determinism, the four forces, the
vectorised rollout against one candidate at a time, and its failure modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kinds.rover.field import ARRIVED, HIT_ROCK, REASONS, STALLED, PotentialField
from sim.kinds.rover.terrain import build_terrain, derive, mesh
from tests.kinds.rover.rover_cases import FLAT, HILLY, rover


def _field(cfg):
    t = build_terrain(cfg)
    return t, PotentialField(t, cfg.planner, cfg.start, cfg.goal, cfg.rover.footprint_radius)


def test_sampler_and_mesh_are_exact_on_a_plane() -> None:
    ny, nx, res = 20, 30, 0.5
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    z = 0.3 * X - 0.2 * Y + 1.0
    t = derive(z, res, np.zeros((0, 3)), np.zeros(0), 1.0)
    pts = np.random.default_rng(0).uniform(1.0, 9.0, (50, 2))
    expect = 0.3 * pts[:, 0] - 0.2 * pts[:, 1] + 1.0
    assert t.sampler("heights")(pts)[:, 0] == pytest.approx(expect)
    assert t.sampler("grad")(pts) == pytest.approx(np.tile([0.3, -0.2], (50, 1)))
    h, n = mesh(t).height(pts)
    assert h == pytest.approx(expect)
    assert n == pytest.approx(np.tile(np.array([-0.3, 0.2, 1.0]) / math.sqrt(1.13), (50, 1)))


def test_terrain_is_seeded_and_rocks_keep_clear(hilly) -> None:
    a, b = build_terrain(hilly), build_terrain(hilly)
    assert np.array_equal(a.heights, b.heights) and np.array_equal(a.rocks, b.rocks)
    other = build_terrain(rover(HILLY, seed="6"))
    assert not np.array_equal(a.heights, other.heights)
    assert len(a.rocks) == 2  # one fixed, one drawn
    reach = hilly.rover.footprint_radius + hilly.rover.clearance
    assert a.rock_clearance(np.array([hilly.start, hilly.goal])).min() > reach
    # the clearance map is the exact distance to the nearest rock's edge at the grid nodes
    xy = np.stack(np.meshgrid(a.xs, a.ys), axis=-1)
    assert a.clearance == pytest.approx(a.rock_clearance(xy))


def test_forces_point_where_the_lecture_says(hilly) -> None:
    t, f = _field(hilly)
    rock = t.rocks[0]
    q = np.array([[rock[0] - 2.0, rock[1]], [rock[0], rock[1] - 2.0]])
    e = np.array([[1.0, 0.0], [0.0, 1.0]])
    att, rep, tan, grad = f.forces(q, e)
    to_goal = np.asarray(hilly.goal) - q
    assert att == pytest.approx(to_goal / np.linalg.norm(to_goal, axis=1, keepdims=True))
    away = q - rock[:2]
    assert np.all(np.einsum("ij,ij->i", rep, away) > 0)  # pushed off the rock
    assert np.einsum("ij,ij->i", tan, rep) == pytest.approx(0.0, abs=1e-9)  # round it
    assert np.linalg.norm(tan, axis=1) == pytest.approx(np.linalg.norm(rep, axis=1))
    assert np.all(np.einsum("ij,ij->i", tan, to_goal) >= 0)  # on the goal's side
    g = t.sampler("grad_fp")(q)
    assert np.all(np.einsum("ij,ij->i", grad, g) < 0)  # downhill
    j, i = np.unravel_index(np.argmax(t.clearance), t.clearance.shape)
    far = np.array([[t.xs[i], t.ys[j]]])
    assert t.clearance[j, i] - f.reach > hilly.planner.q_star
    assert np.linalg.norm(f.forces(far, e[:1])[1]) == 0.0  # beyond Q*


def test_rollout_of_a_population_equals_one_at_a_time(hilly) -> None:
    _, f = _field(hilly)
    W = np.random.default_rng(3).uniform(0, 10, (12, 4))
    together = f.rollout(W)
    assert len(np.unique(together.status)) > 1  # the batch mixes outcomes
    for i in range(len(W)):
        alone = f.rollout(W[i : i + 1])
        assert alone.status[0] == together.status[i]
        n = alone.n_points[0]
        assert together.n_points[i] == n
        assert np.array_equal(alone.path(0), together.path(i))


def test_straight_to_the_goal_on_flat_ground(flat) -> None:
    _, f = _field(flat)
    ro = f.rollout(np.array([[1.0, 1.0, 1.0, 1.0]]))
    assert ro.status[0] == ARRIVED and ro.final_distance[0] == 0.0
    p = ro.path(0)
    assert np.abs(p[:, 1] - 4.0).max() < 1e-9
    assert np.all(np.diff(p[:, 0]) > 0)


def test_rock_on_the_line_is_hit_or_avoided(flat) -> None:
    cfg = rover(FLAT + "rocks: {fixed: [{center: [6.0, 4.1], radius: 0.5}]}\n")
    _, f = _field(cfg)
    ro = f.rollout(np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 0.0]]))
    assert ro.status[0] == HIT_ROCK
    assert ro.status[1] == ARRIVED
    gap = f.terrain.rock_clearance(ro.path(1)) - f.reach
    assert gap.min() > 0.0


def test_wall_of_rocks_is_a_local_minimum(flat) -> None:
    wall = ", ".join(f"{{center: [6.5, {y:.1f}], radius: 0.45}}" for y in np.arange(0.2, 8.0, 0.8))
    cfg = rover(FLAT + f"rocks: {{fixed: [{wall}]}}\n")
    _, f = _field(cfg)
    ro = f.rollout(np.array([[1.0, 2.0, 0.0, 0.0]]))
    assert ro.status[0] == STALLED
    assert "local minimum" in REASONS[int(ro.status[0])]


def test_rollout_steps_along_the_weighted_forces(hilly) -> None:
    """The rollout writes the field out for speed; its steps must follow `forces`."""
    _, f = _field(hilly)
    W = np.random.default_rng(7).uniform(0, 10, (6, 4))
    ro = f.rollout(W)
    step = hilly.planner.step
    for i, w in enumerate(W):
        p = ro.path(i)
        e = (np.asarray(hilly.goal) - p[0]) / np.linalg.norm(np.asarray(hilly.goal) - p[0])
        for k in range(min(len(p) - 1, 30)):
            F = np.tensordot(w, f.forces(p[k : k + 1], e[None]), axes=1)[0]
            e = F / np.linalg.norm(F)
            if np.linalg.norm(p[k + 1] - hilly.goal) > 1e-9:  # not the snap onto the goal
                assert p[k + 1] == pytest.approx(p[k] + step * e, abs=1e-9)
