"""The rover's potential field against hand-worked cases and a reference written from the
module's docstring (scipy's interpolator over the terrain maps, 3D chassis axes for the
slope force): the four forces, straight paths in all four directions, rock hits and edge
crossings at the exact point, stalls, the step budget, and turning paths on hilly ground."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from sim.kinds.rover.config import PlannerConfig
from sim.kinds.rover.field import (
    ARRIVED,
    HIT_ROCK,
    LEFT_TERRAIN,
    MIN_GAP,
    OUT_OF_STEPS,
    REASONS,
    STALLED,
    PotentialField,
)
from sim.kinds.rover.terrain import derive

REACH = 0.5


def _field(
    rocks=(),
    start=(2.0, 4.0),
    goal=(10.0, 4.0),
    size=(12.0, 8.0),
    res=0.25,
    z=None,
    reach=REACH,
    **planner,
) -> PotentialField:
    """A field over flat ground (or heights z) with the given rocks (x, y, r)."""
    ny, nx = round(size[1] / res) + 1, round(size[0] / res) + 1
    heights = np.zeros((ny, nx)) if z is None else z
    rk = np.asarray(rocks, float).reshape(-1, 3)
    t = derive(heights, res, rk, 0.6 * rk[:, 2], 1.0)
    return PotentialField(t, PlannerConfig(**planner), start, goal, reach)


def _segment(a, b, step: float = 0.25) -> np.ndarray:
    """Points a, a + step u, ..., b (inclusive) along an axis-parallel segment, exactly."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = round(np.abs(b - a).sum() / step)
    return a + np.sign(b - a) * step * np.arange(n + 1)[:, None]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# -- the reference field, from the docstring -----------------------------------------------
class Reference:
    """F = w1 F_att + w2 F_rep + w3 F_tan + w4 F_grad from the maps, interpolated by scipy."""

    def __init__(self, f: PotentialField):
        t = f.terrain
        grid = (t.ys, t.xs)
        self.grad_fp = RegularGridInterpolator(grid, t.grad_fp)
        self.clear = RegularGridInterpolator(grid, t.clearance)
        self.away = RegularGridInterpolator(grid, t.clearance_grad)
        self.f = f

    def forces(self, q: np.ndarray, e: np.ndarray) -> np.ndarray:
        cfg, yx = self.f.cfg, q[:, ::-1]
        d = self.f.goal - q
        dist = np.linalg.norm(d, axis=1, keepdims=True)
        att = cfg.zeta * (d / dist if cfg.attraction == "conic" else d)
        gap = self.clear(yx) - self.f.reach
        g = np.maximum(gap, MIN_GAP)
        mag = np.where(gap < cfg.q_star, cfg.eta * (1 / g - 1 / cfg.q_star) / g**2, 0.0)
        n = self.away(yx)
        rep = mag[:, None] * n
        ccw = np.column_stack([-n[:, 1], n[:, 0]])  # n turned +90 degrees
        towards = np.where(np.sum(ccw * d, axis=1) >= 0, 1.0, -1.0)  # the goal's side
        tan = mag[:, None] * towards[:, None] * ccw
        return np.stack([att, rep, tan, slope_force(self.grad_fp(yx), e)])


def slope_force(g: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Gravity (0, 0, -1) along the chassis' two axes tilted onto the plane of gradient g
    (forward over e, lateral over e turned left), each put back on its horizontal direction."""
    lat = np.column_stack([-e[:, 1], e[:, 0]])
    out = np.zeros_like(e)
    for axis in (e, lat):
        rise = np.sum(g * axis, axis=1)
        tilted = np.column_stack([axis, rise]) / np.sqrt(1 + rise**2)[:, None]  # unit, 3D
        along = tilted @ np.array([0.0, 0.0, -1.0])
        out += along[:, None] * axis
    return out


# -- the forces ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "goal", [(10.0, 4.0), (1.0, 4.0), (6.0, 7.5), (6.0, 0.5), (1.0, 7.0)], ids=list("EWNSD")
)
def test_attraction_is_unit_towards_the_goal_or_zeta_d(goal) -> None:
    """Attraction is zeta times the unit vector (conic) or the vector (parabolic)."""
    # Conic: zeta times the unit vector to the goal (east, west, north, south, diagonal);
    # parabolic: zeta times the vector; nothing (no NaN) at the goal itself.
    q = np.array([[6.0, 4.0], [3.3, 2.1], [goal[0], goal[1]]])
    e = np.tile([1.0, 0.0], (3, 1))
    d = np.asarray(goal) - q
    att = _field(goal=goal, zeta=2.5).forces(q, e)[0]
    assert att[:2] == pytest.approx(2.5 * _unit(d[:2]), abs=1e-12)
    assert np.linalg.norm(att[:2], axis=1) == pytest.approx([2.5, 2.5])
    assert np.all(att[2] == 0.0)
    par = _field(goal=goal, zeta=0.4, attraction="parabolic").forces(q, e)[0]
    assert par == pytest.approx(0.4 * d, abs=1e-12)


def test_repulsion_of_a_rock_ahead_follows_the_law_and_points_away() -> None:
    """A rock ahead repels by eta (1/D - 1/Q*) / D^2, away from it, none beyond Q*."""
    # Rock r = 0.5 at (6, 4), points due west of it on grid nodes: |F_rep| = eta (1/D - 1/Q*)
    # / D^2 with D = 6 - x - r - reach, pointing west; none from D = Q* on; D clamped at
    # MIN_GAP on and inside the rock.
    f = _field(rocks=[(6.0, 4.0, 0.5)], eta=1.5, q_star=3.0)
    q = _segment((1.0, 4.0), (5.75, 4.0))
    x = q[:, 0]
    e = np.tile([1.0, 0.0], (len(x), 1))
    _, rep, tan, grad = f.forces(q, e)
    D = 6.0 - x - 0.5 - REACH
    Dc = np.maximum(D, MIN_GAP)
    want = np.where(D < 3.0, 1.5 * (1 / Dc - 1 / 3.0) / Dc**2, 0.0)
    assert -rep[:, 0] == pytest.approx(want, rel=1e-9, abs=1e-12)
    assert np.all(rep[:, 1] == 0.0) and np.all(rep[D < 3.0, 0] < 0)
    assert want[x == 4.0] == pytest.approx(1.5 * (1 - 1 / 3))  # D = 1 by hand
    assert want[x == 5.0] == pytest.approx(1.5 * (1e3 - 1 / 3) * 1e6)  # D = 0: MIN_GAP
    assert np.all(rep[x <= 2.0] == 0.0) and np.all(grad == 0.0)
    assert np.linalg.norm(tan, axis=1) == pytest.approx(np.linalg.norm(rep, axis=1))


@pytest.mark.parametrize(
    ("rock", "q", "goal", "away", "turn"),
    [
        # east-bound, goal straight behind the rock: the tie turns n counter-clockwise
        ((6.0, 4.0), (3.0, 4.0), (10.0, 4.0), (-1, 0), (0, -1)),
        ((6.0, 4.0), (3.0, 4.0), (10.0, 5.0), (-1, 0), (0, 1)),  # goal north of the line
        ((6.0, 4.0), (3.0, 4.0), (10.0, 3.0), (-1, 0), (0, -1)),  # goal south
        ((6.0, 4.0), (9.0, 4.0), (1.0, 3.5), (1, 0), (0, -1)),  # west-bound, goal south
        ((6.0, 4.0), (9.0, 4.0), (1.0, 4.5), (1, 0), (0, 1)),  # west-bound, goal north
        ((6.0, 5.0), (6.0, 2.0), (4.0, 7.5), (0, -1), (-1, 0)),  # north-bound, goal west
        ((6.0, 3.0), (6.0, 6.0), (9.0, 0.5), (0, 1), (1, 0)),  # south-bound, goal east
    ],
    ids=["E-tie", "E-left", "E-right", "W-left", "W-right", "N-left", "S-left"],
)
def test_tangential_force_goes_round_the_rock_on_the_goals_side(rock, q, goal, away, turn) -> None:
    """F_tan is F_rep turned 90 degrees to the goal's side; the rollout steps that way."""
    # F_rep points from the rock to q; F_tan is as large, perpendicular, to the goal's side;
    # the rollout's first step with only w3 goes exactly that way.
    f = _field(rocks=[(*rock, 0.5)], start=q, goal=goal)
    qq = np.array([q])
    _, rep, tan, _ = f.forces(qq, _unit(np.array([goal]) - qq))
    size = np.linalg.norm(rep[0])
    D = 3.0 - 0.5 - REACH
    assert size == pytest.approx((1 / D - 1 / 3.0) / D**2)
    assert rep[0] == pytest.approx(size * np.array(away), abs=1e-12)
    assert tan[0] == pytest.approx(size * np.array(turn), abs=1e-12)
    ro = f.rollout(np.array([[0.0, 0.0, 1.0, 0.0], [0.0, 1.0, 0.0, 0.0]]))
    assert ro.paths[0, 1] == pytest.approx(np.array(q) + 0.25 * np.array(turn), abs=1e-12)
    assert ro.paths[1, 1] == pytest.approx(np.array(q) + 0.25 * np.array(away), abs=1e-12)


def _plane_field(a: float, b: float, goal=(10.0, 9.0)) -> PotentialField:
    res, size = 0.25, (16.0, 12.0)
    ny, nx = round(size[1] / res) + 1, round(size[0] / res) + 1
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    return _field(start=(5.0, 4.0), goal=goal, size=size, res=res, z=a * X + b * Y)


@pytest.mark.parametrize(("a", "b"), [(0.5, 0.0), (0.0, -0.4), (0.3, 0.45), (-0.6, 0.2)])
def test_slope_force_is_gravity_along_the_tilted_chassis(a: float, b: float) -> None:
    """On a tilted plane F_grad is gravity along the chassis' tilted axes, downhill."""
    # Tilted plane z = a x + b y, headings all round: F_grad = gravity's share along the
    # chassis' forward and lateral axes (3D by hand); downhill; east on z = 0.5 x is
    # -sin(atan 0.5) = -1/sqrt(5) whichever way the rover heads.
    f = _plane_field(a, b)
    angles = np.linspace(0, 2 * np.pi, 16, endpoint=False) + 0.1
    e = np.column_stack([np.cos(angles), np.sin(angles)])
    q = np.random.default_rng(5).uniform(4.0, 8.0, (16, 2))  # 2 m (4 sigma) from the edges
    grad = f.forces(q, e)[3]
    assert grad == pytest.approx(slope_force(np.tile([a, b], (16, 1)), e), abs=1e-9)
    assert np.all(grad @ np.array([a, b]) < 0)
    if (a, b) == (0.5, 0.0):
        e4 = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
        g4 = f.forces(q[:4], e4)[3]
        assert g4 == pytest.approx(np.tile([-1 / math.sqrt(5), 0.0], (4, 1)), abs=1e-9)


def test_forces_between_nodes_match_the_reference_on_hilly_ground() -> None:
    """All four forces at random points match the docstring's formulas."""
    # Random heights, two rocks, random points and headings: all four forces as the
    # docstring's formulas over scipy-interpolated maps.
    rng = np.random.default_rng(9)
    z = np.cumsum(np.cumsum(rng.normal(0, 0.02, (33, 49)), axis=0), axis=1)
    f = _field(rocks=[(6.0, 4.3, 0.6), (9.2, 2.0, 0.4)], z=z, goal=(10.5, 6.5), eta=2.0)
    q = rng.uniform(1.0, 11.0, (200, 2)) * [1.0, 0.65]
    e = _unit(rng.normal(size=(200, 2)))
    got = f.forces(q, e)
    want = Reference(f).forces(q, e)
    assert np.count_nonzero(np.linalg.norm(want[1], axis=1)) > 50  # many feel a rock
    for k in range(4):
        assert got[k] == pytest.approx(want[k], rel=1e-8, abs=1e-10), k


# -- paths ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("start", "goal"),
    [
        ((2.0, 4.0), (6.0, 4.0)),
        ((10.0, 4.0), (6.0, 4.0)),
        ((6.0, 1.0), (6.0, 5.0)),
        ((6.0, 7.0), (6.0, 3.0)),
    ],
    ids=["east", "west", "north", "south"],
)
def test_flat_ground_paths_are_straight_steps_snapping_onto_the_goal(start, goal) -> None:
    """4 m on flat ground, step 0.25, tolerance 0.5: start, 13 steps, then the goal."""
    f = _field(start=start, goal=goal)
    ro = f.rollout(np.array([[1.0, 1.0, 1.0, 1.0], [3.0, 0.0, 0.0, 0.0]]))
    a, g = np.array(start), np.array(goal)
    u = (g - a) / 4.0
    want = np.vstack([_segment(a, a + 3.25 * u), g])
    for p in range(2):
        assert ro.status[p] == ARRIVED and ro.arrived[p] and ro.n_points[p] == 15
        assert ro.path(p) == pytest.approx(want, abs=1e-12)
        assert np.array_equal(ro.path(p)[-1], g) and ro.final_distance[p] == 0.0


@pytest.mark.parametrize(
    ("start", "goal", "rock", "last"),
    [
        ((2.0, 4.0), (10.0, 4.0), (6.0, 4.0), (5.0, 4.0)),
        ((10.0, 4.0), (2.0, 4.0), (6.0, 4.0), (7.0, 4.0)),
        ((6.0, 2.0), (6.0, 11.0), (6.0, 6.0), (6.0, 5.0)),
        ((6.0, 10.0), (6.0, 1.0), (6.0, 6.0), (6.0, 7.0)),
    ],
    ids=["east", "west", "north", "south"],
)
def test_rock_on_the_way_stops_the_path_at_the_last_point_clear_of_it(
    start, goal, rock, last
) -> None:
    """A rock ahead ends the path at its last point clear of the rock, flagged."""
    # Only attraction, rock r 0.5 dead ahead, reach 0.5: the gap of the points on the line
    # is 5 - x (east); the last point kept touches (gap 0), the next (gap -0.25) is dropped.
    f = _field(rocks=[(*rock, 0.5)], start=start, goal=goal, size=(12.0, 12.0))
    ro = f.rollout(np.array([[1.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]))
    want = _segment(start, last)
    assert ro.status.tolist() == [HIT_ROCK, HIT_ROCK]
    assert REASONS[HIT_ROCK] == "ran into a rock"
    assert ro.n_points.tolist() == [13, 13]
    assert ro.path(0) == pytest.approx(want, abs=1e-12)
    assert np.all(ro.paths[0, 13:] == ro.paths[0, 12])
    gap = f.terrain.rock_clearance(ro.path(0)) - REACH
    assert gap.min() == pytest.approx(0.0, abs=1e-12) and gap.min() >= -1e-12
    assert ro.final_distance[0] == pytest.approx(np.linalg.norm(np.array(goal) - last))


def test_start_inside_a_rock_is_a_hit_with_the_start_alone() -> None:
    """A start inside a rock is a hit keeping just the start."""
    # A path whose start is in a rock keeps just its start, even when its first (long) step
    # would leave the rock behind.
    ro = _field(rocks=[(2.5, 4.0, 0.4)]).rollout(np.array([[1.0, 1.0, 1.0, 1.0]]))
    assert ro.status[0] == HIT_ROCK and ro.n_points[0] == 1
    assert ro.path(0).tolist() == [[2.0, 4.0]]
    ro = _field(rocks=[(1.8, 4.0, 0.3)], step=1.0).rollout(np.array([[1.0, 0.0, 0.0, 0.0]]))
    assert ro.status[0] == HIT_ROCK and ro.n_points[0] == 1
    assert np.all(ro.paths[0] == [2.0, 4.0])


@pytest.mark.parametrize(
    ("start", "goal", "last"),
    [
        ((6.0, 4.0), (20.0, 4.0), (11.5, 4.0)),
        ((6.0, 4.0), (-8.0, 4.0), (0.5, 4.0)),
        ((6.0, 4.0), (6.0, 20.0), (6.0, 7.5)),
        ((6.0, 4.0), (6.0, -9.0), (6.0, 0.5)),
    ],
    ids=["east", "west", "north", "south"],
)
def test_path_to_a_goal_off_the_map_leaves_the_terrain_at_its_edge(start, goal, last) -> None:
    """A goal off the map: the path ends at the edge less the reach, flagged."""
    # Goal beyond the 12 x 8 map: the last point kept is the edge less the reach (on it is
    # still inside), the next one is dropped and the path flagged.
    f = _field(start=start, goal=goal)
    ro = f.rollout(np.array([[1.0, 1.0, 1.0, 1.0]]))
    want = _segment(start, last)
    n = len(want)
    assert ro.status[0] == LEFT_TERRAIN and REASONS[LEFT_TERRAIN] == "left the terrain"
    assert ro.n_points[0] == n and ro.path(0) == pytest.approx(want, abs=1e-12)
    assert f.terrain.inside(ro.path(0), pad=REACH).all()


def test_wall_stall_follows_the_window_rule() -> None:
    """A wall of rocks stalls exactly when the window's net advance falls short."""
    # A wall across the way: stalled once the net advance over `stall_window` steps falls
    # below stall_progress * window * step, and not a step earlier.
    wall = [(6.5, y, 0.45) for y in np.arange(0.2, 8.0, 0.8)]
    for win, share in ((24, 0.25), (10, 0.5), (6, 0.1)):
        f = _field(rocks=wall, stall_window=win, stall_progress=share)
        ro = f.rollout(np.array([[1.0, 2.0, 0.0, 0.0], [1.0, 3.0, 0.5, 0.0]]))
        need = share * win * 0.25
        for p in range(2):
            path = ro.path(p)
            assert ro.status[p] == STALLED, (win, p)
            assert REASONS[STALLED] == "stalled in a local minimum of the field"
            advance = np.linalg.norm(path[win:] - path[:-win], axis=1)
            assert advance[-1] < need and np.all(advance[:-1] >= need), (win, p)


@pytest.mark.parametrize("win", [6, 24])
def test_rocking_in_front_of_a_rock_stalls_at_the_first_full_window(win: int) -> None:
    """Rocking in front of a rock stalls after exactly one window."""
    # w = (1, 3, 0, 0), rock 2 m ahead: pushed back to x = 1.75, pulled to 2.0, back... the
    # first window's net advance is nil, so the stall comes after exactly `win` steps.
    f = _field(rocks=[(4.0, 4.0, 0.5)], stall_window=win)
    ro = f.rollout(np.array([[1.0, 3.0, 0.0, 0.0]]))
    assert ro.status[0] == STALLED and ro.n_points[0] == win + 1
    rocking = np.where(np.arange(win + 1) % 2 == 0, 2.0, 1.75)
    assert ro.path(0) == pytest.approx(np.column_stack([rocking, np.full(win + 1, 4.0)]))


def test_attraction_balanced_by_repulsion_is_a_stall() -> None:
    """An exact balance of pull and push (F = 0) is a stall."""
    # eta 2, Q* 2: at gap 1 (x = 3) the repulsion is exactly 1 and cancels the unit pull;
    # with F = 0 the path stalls there even when the window (2) would see progress.
    f = _field(rocks=[(5.0, 4.0, 0.5)], eta=2.0, q_star=2.0, stall_window=2)
    D = 5.0 - 3.0 - 0.5 - REACH
    assert 2.0 * (1 / D - 1 / 2.0) / D**2 == 1.0
    ro = f.rollout(np.array([[1.0, 1.0, 0.0, 0.0]]))
    assert ro.status[0] == STALLED and ro.n_points[0] <= 6
    assert ro.path(0)[:5] == pytest.approx(_segment((2.0, 4.0), (3.0, 4.0)), abs=1e-12)


def test_no_force_is_a_stall_at_once() -> None:
    """All weights zero: no direction to follow, stalled at the first step."""
    ro = _field().rollout(np.zeros((1, 4)))
    assert ro.status[0] == STALLED and ro.n_points[0] <= 2


def test_step_budget_is_max_length_times_the_distance() -> None:
    """The step budget is ceil(max_length d / step) + 1; a longer detour runs out."""
    # ceil(max_length * |goal - start| / step) + 1 steps; a detour longer than that runs
    # out: every step taken, the rest of the row repeats the last point.
    f = _field(rocks=[(6.0, 4.1, 0.5)], max_length=1.05)
    assert f.max_steps == math.ceil(1.05 * 8.0 / 0.25) + 1 == 35
    assert _field(start=(1.0, 1.0), goal=(4.0, 5.0), max_length=2.0).max_steps == 41
    ro = f.rollout(np.array([[1.0, 4.0, 4.0, 0.0], [1.0, 0.0, 0.0, 0.0]]))
    assert ro.status.tolist() == [OUT_OF_STEPS, HIT_ROCK]
    assert ro.n_points[0] == f.max_steps + 1 and ro.paths.shape[1] == f.max_steps + 1
    assert ro.final_distance[0] == pytest.approx(np.linalg.norm(ro.path(0)[-1] - f.goal))
    assert ro.final_distance[0] > 0.5 and not ro.arrived.any()
    assert np.all(ro.paths[1, ro.n_points[1] :] == ro.path(1)[-1])


def _hilly_field(start, goal, **planner) -> PotentialField:
    rng = np.random.default_rng(21)
    X, Y = np.meshgrid(np.arange(49) * 0.25, np.arange(41) * 0.25)
    z = 0.08 * X - 0.05 * Y + 0.6 * np.exp(-((X - 5.5) ** 2 + (Y - 3.5) ** 2) / 3.0)
    z += 0.02 * rng.normal(size=z.shape)
    rocks = [(6.2, 6.1, 0.5), (4.0, 4.6, 0.35), (8.3, 3.3, 0.45)]
    return _field(rocks=rocks, start=start, goal=goal, size=(12.0, 10.0), z=z, **planner)


@pytest.mark.parametrize(
    ("start", "goal", "planner"),
    [
        ((10.5, 8.5), (1.5, 1.5), {}),  # south-west
        ((1.5, 8.0), (10.0, 2.0), {"attraction": "parabolic", "zeta": 0.3}),  # south-east
        ((10.0, 1.5), (2.0, 8.5), {"eta": 3.0, "q_star": 1.5}),  # north-west
    ],
    ids=["SW", "SE-parabolic", "NW"],
)
def test_turning_paths_on_hilly_ground_step_along_the_reference_field(start, goal, planner):
    """Turning paths on hilly ground follow the reference field step by step."""
    # Random weights, sloped and bumpy ground, three rocks: each step is `step` along the
    # reference F at the point for the heading of the step before (the first towards the
    # goal), until the snap onto the goal; hits and edge crossings are genuine.
    f = _hilly_field(start, goal, **planner)
    ref = Reference(f)
    W = np.random.default_rng(8).uniform(0.0, 5.0, (10, 4))
    W = np.vstack([W, [[1.0, 0.0, 0.0, 0.0], [2.0, 0.05, 0.0, 1.0]]])  # the first hits a rock
    ro = f.rollout(W)
    assert ro.status[-2] == HIT_ROCK
    turned = 0
    for p, w in enumerate(W):
        path = ro.path(p)
        steps = np.diff(path, axis=0)
        # the heading at each point: the step that led there, the first towards the goal
        e = np.vstack([_unit(f.goal - path[:1]), steps[:-1] / 0.25]) if len(steps) else None
        if e is None:
            continue
        F = np.tensordot(w, ref.forces(path[:-1], e), axes=1)
        taken = path[:-1] + 0.25 * _unit(F)
        snapped = np.array_equal(path[-1], f.goal)
        k = len(steps) - 1 if snapped else len(steps)
        assert path[1 : k + 1] == pytest.approx(taken[:k], abs=1e-9), p
        if snapped:
            assert np.linalg.norm(taken[-1] - f.goal) <= 0.5
        cosines = np.sum(steps[1:] * steps[:-1], axis=1) / 0.25**2
        turned += bool(len(cosines) and cosines.min() < 0.9)
        gap = ref.clear(path[:, ::-1]) - REACH
        assert gap.min() >= -1e-12, p  # no kept point in a rock
        if ro.status[p] == HIT_ROCK:  # the dropped point: one more step in the rock
            F = np.tensordot(w, ref.forces(path[-1:], _unit(steps[-1:])), axes=1)
            nxt = path[-1] + 0.25 * _unit(F)
            assert ref.clear(nxt[:, ::-1])[0] - REACH < 0.0, p
        if ro.status[p] == LEFT_TERRAIN:
            F = np.tensordot(w, ref.forces(path[-1:], _unit(steps[-1:])), axes=1)
            nxt = path[-1] + 0.25 * _unit(F)
            assert not f.terrain.inside(nxt, pad=REACH)[0], p
        assert f.terrain.inside(path, pad=REACH).all()
        if ro.status[p] == ARRIVED:
            assert np.array_equal(path[-1], f.goal) and ro.final_distance[p] == 0.0
    assert turned >= 3  # the paths bend, not just straight lines
    assert len(set(ro.status.tolist())) >= 3
