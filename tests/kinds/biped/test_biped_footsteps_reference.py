"""Footstep planning against independent references: random heights (seeded bumps and
roughness, not a plane) sampled by a bilinear interpolation of our own, west-bound paths that
turn both ways, the step geometry by hand, obstacles and cracks, the speed map and arrival
time on hand-built grids."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped.walk import footsteps as fs
from sim.kinds.biped.walk import terrain as walk_terrain
from sim.kinds.biped.walk.config import SpeedConfig

D = 0.08  # half the ankles' lateral distance (hip width 0.16)


def _bumpy_yaml(start, goal, seed: int, extra: str = "") -> str:
    rng = np.random.default_rng(seed)
    n = 7
    bumps = ", ".join(
        f"{{center: [{x:.3f}, {y:.3f}], radius: {r:.3f}, height: {h:.4f}}}"
        for x, y, r, h in zip(
            rng.uniform(0, 3, n),
            rng.uniform(0, 2.6, n),
            rng.uniform(0.6, 1.0, n),
            rng.uniform(-0.03, 0.03, n),
            strict=True,
        )
    )
    return (
        f"name: t\nkind: biped_walk\nseed: {seed}\nterrain:\n  size: [3.0, 2.6]\n"
        f"  bumps: [{bumps}]\n  roughness: {{amplitude: 0.002, wavelength: 0.6}}\n{extra}"
        f"start: [{start[0]}, {start[1]}]\ngoal: [{goal[0]}, {goal[1]}]\n"
    )


def _west_then_north() -> np.ndarray:
    """West along y = 0.5, a right turn (radius 1 m) to north along x = 0.6."""
    straight = np.column_stack([np.linspace(2.6, 1.6, 26), np.full(26, 0.5)])
    th = np.linspace(-0.5 * np.pi, -np.pi, 40)
    arc = np.column_stack([1.6 + np.cos(th), 1.5 + np.sin(th)])
    north = np.column_stack([np.full(16, 0.6), np.linspace(1.5, 2.1, 16)])
    return np.vstack([straight, arc[1:], north[1:]])


def _west_s_curve() -> np.ndarray:
    """West from x = 2.6 to 0.5, swinging south then north (turns both ways)."""
    s = np.linspace(0.0, 2.1, 106)
    return np.column_stack([2.6 - s, 1.3 - 0.15 * np.sin(np.pi * s / 1.05)])


PATHS = {"west_then_north": _west_then_north, "west_s_curve": _west_s_curve}


def _bilinear(z: np.ndarray, res: float, xy) -> float:
    """Our own bilinear interpolation of the height grid z[j, i] at (x, y)."""
    fx, fy = xy[0] / res, xy[1] / res
    i, j = math.floor(fx), math.floor(fy)
    u, v = fx - i, fy - j
    return float(
        (1 - u) * (1 - v) * z[j, i]
        + u * (1 - v) * z[j, i + 1]
        + (1 - u) * v * z[j + 1, i]
        + u * v * z[j + 1, i + 1]
    )


def _sole_points(pose, foot, n=(7, 5)) -> np.ndarray:
    x, y, _, yaw = pose
    U, V = np.meshgrid(
        np.linspace(-foot.l_ab, foot.l_af, n[0]), np.linspace(-foot.l_fw / 2, foot.l_fw / 2, n[1])
    )
    c, s = math.cos(yaw), math.sin(yaw)
    return np.column_stack([x + c * U.ravel() - s * V.ravel(), y + s * U.ravel() + c * V.ravel()])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


@pytest.fixture(scope="module", params=list(PATHS))
def bumpy(request):
    path = PATHS[request.param]()
    cfg = parse_scenario(_bumpy_yaml(path[0], path[-1], seed=7))
    ground = walk_terrain.build(cfg)
    assert np.ptp(ground.heights) > 0.03  # hills and hollows, not a plane
    return cfg, ground, path


@pytest.fixture
def planned(bumpy):
    """Planned in each test, so each test is seen to run the planner."""
    cfg, ground, path = bumpy
    return cfg, ground, path, fs.plan_footsteps(ground, cfg, path)


def test_footsteps_start_beside_the_start_facing_along_the_path(planned) -> None:
    """The first stance (left) foot is d to the left of the start, facing the path (west)."""
    cfg, ground, path, plan = planned
    x, y, z, yaw = plan.start_pose
    ahead = path[5] - path[0]
    assert yaw == pytest.approx(math.atan2(ahead[1], ahead[0])) and math.cos(yaw) < -0.9
    left = np.array([-math.sin(yaw), math.cos(yaw)])
    np.testing.assert_allclose([x, y], np.asarray(cfg.start) + D * left, atol=1e-12)
    assert z == pytest.approx(_bilinear(ground.heights, 0.02, (x, y)), abs=1e-12)
    rx, ry, rz, ryaw = plan.rear
    rear = np.asarray(cfg.start) - D * left - 0.16 * np.array([math.cos(yaw), math.sin(yaw)])
    np.testing.assert_allclose([rx, ry], rear, atol=1e-12)
    assert ryaw == yaw and rz == pytest.approx(_bilinear(ground.heights, 0.02, (rx, ry)))
    assert plan.steps[0].side == "left" and plan.steps[1].side == "right"


def test_each_step_is_one_step_length_ahead_and_two_half_spacings_aside(planned) -> None:
    """Landing in the stance frame turned by half the turn: (L, -2d) after a left stance,
    (L, +2d) after a right one; heading changed by the turn; steps alternate and chain."""
    _, _, _, plan = planned
    prev = plan.start_pose
    for k, st in enumerate(plan.steps):
        assert st.index == k and st.side == ("left" if k % 2 == 0 else "right")
        assert st.stance == prev
        x, y, _, yaw = st.stance
        lx, ly, _, lyaw = st.landing
        a = yaw + 0.5 * st.turn
        own = (
            math.cos(a) * (lx - x) + math.sin(a) * (ly - y),
            -math.sin(a) * (lx - x) + math.cos(a) * (ly - y),
        )
        side = -1.0 if st.side == "left" else 1.0
        np.testing.assert_allclose(own, (st.length, side * 2 * D), atol=1e-12)
        assert lyaw == pytest.approx(yaw + st.turn, abs=1e-12)
        prev = st.landing


def test_steps_stay_within_the_reach_and_turning_limits(planned) -> None:
    """Lengths in [min_step, max_step] on a 1 cm grid; |turn| <= max_turn; turns on flat
    ground only; most length changes within max_change."""
    cfg, _, _, plan = planned
    f = cfg.footsteps
    turns = np.array([s.turn for s in plan.steps])
    lengths = np.array([s.length for s in plan.steps])
    assert np.all((lengths >= f.min_step - 1e-9) & (lengths <= f.max_step + 1e-9))
    np.testing.assert_allclose(lengths * 100, np.round(lengths * 100), atol=1e-6)
    assert np.all(np.abs(turns) <= f.max_turn + 1e-12)
    for s in plan.steps:
        if s.terrain == "slope":
            assert s.turn == 0.0 and abs(s.rise) > f.flat_tol
    changes = np.abs(np.diff([f.step_length, *lengths]))
    assert np.mean(changes <= f.max_change + 1e-9) > 0.9
    # the nominal length where nothing is in the way and the goal is far
    assert np.median(lengths[:-3]) == pytest.approx(f.step_length)


def test_each_sole_rests_on_the_terrain_under_it(planned) -> None:
    """The landing sole's height is the terrain's (own bilinear) at its point; the ground under
    the whole sole is within sole_tol of a plane; rise and terrain type agree with it."""
    cfg, ground, _, plan = planned
    res, z = 0.02, ground.heights
    for s in plan.steps:
        x, y, h, _ = s.landing
        assert h == pytest.approx(_bilinear(z, res, (x, y)), abs=1e-12)
        dz = h - s.stance[2]
        if abs(dz) <= cfg.footsteps.flat_tol:
            assert s.terrain == "flat" and s.rise == 0.0
        else:
            assert s.terrain == "slope" and s.rise == pytest.approx(dz, abs=1e-12)
        pts = _sole_points(s.landing, cfg.robot.foot, (9, 6))
        hs = np.array([_bilinear(z, res, p) for p in pts])
        A = np.column_stack([pts, np.ones(len(pts))])
        fit = A @ np.linalg.lstsq(A, hs, rcond=None)[0]
        assert np.abs(fit - hs).max() <= cfg.footsteps.sole_tol + 1e-3
    # heights along the walk vary: the soles follow the relief
    assert np.ptp([s.landing[2] for s in plan.steps]) > 0.01


def test_footsteps_follow_the_path_turn_with_it_and_reach_the_goal(planned) -> None:
    """Every foot within 0.25 m of the path, the heading ending along the path's last
    direction, the last landing near the goal (the walk's centre within goal_tol)."""
    cfg, _, path, plan = planned
    for s in plan.steps:
        assert np.min(np.linalg.norm(path - np.array(s.landing[:2]), axis=1)) < 0.25
    end = path[-1] - path[-4]
    final = plan.steps[-1].landing[3]
    assert abs(_wrap(final - math.atan2(end[1], end[0]))) < 0.35
    headings = np.array([s.stance[3] for s in plan.steps])
    turned = np.array([s.turn for s in plan.steps])
    assert (turned < -0.05).any()  # a right turn on both paths
    if abs(path[-1, 1] - path[0, 1]) < 0.5:  # the S curve turns left as well
        assert (turned > 0.05).any()
    assert np.all(np.cos(headings) < 0.5) or (turned < 0).sum() > 3
    last = plan.steps[-1]
    c, s_ = math.cos(last.landing[3]), math.sin(last.landing[3])
    sign = 1.0 if last.side == "left" else -1.0  # the landing foot is the other one
    centre = np.array(last.landing[:2]) + sign * D * np.array([-s_, c])
    assert np.linalg.norm(centre - np.asarray(cfg.goal)) <= cfg.footsteps.goal_tol + 1e-9
    # one step fewer would not have arrived
    prev = plan.steps[-1].stance
    sign = 1.0 if last.side == "left" else -1.0
    before = np.array(prev[:2]) - sign * D * np.array([-math.sin(prev[3]), math.cos(prev[3])])
    assert np.linalg.norm(before - np.asarray(cfg.goal)) > cfg.footsteps.goal_tol


def test_descriptors_of_a_step_by_hand() -> None:
    """slope = atan(rise / L) on a slope step, 0 on flat; stair height always 0 here."""
    up = fs.Step(0, "left", (0, 0, 0, 0), (0.2, -0.16, 0.03, 0), 0.2, 0.0, 0.03, "slope")
    assert up.slope == pytest.approx(math.atan2(0.03, 0.2))
    assert up.descriptors == pytest.approx((math.atan2(0.03, 0.2), 0.0, 0.0, 0.2))
    down = fs.Step(1, "right", (0, 0, 0, 0), (0, 0, -0.02, 0), 0.15, 0.0, -0.02, "slope")
    assert down.descriptors[0] == pytest.approx(-math.atan2(0.02, 0.15))
    flat = fs.Step(2, "left", (0, 0, 0, 0), (0, 0, 0.005, 0), 0.17, -0.15, 0.0, "flat")
    assert flat.slope == 0.0 and flat.descriptors == pytest.approx((0.0, 0.0, -0.15, 0.17))


def test_landing_of_by_hand() -> None:
    """A left stance facing north puts the right foot L north and 2d east; turns rotate the
    offset by half the turn; the right stance mirrors it."""
    d, L = 0.08, 0.2
    north = (1.0, 2.0, 0.1, math.pi / 2)
    np.testing.assert_allclose(
        fs.landing_of(north, "left", L, 0.0, d, 0.02), (1.16, 2.2, 0.12, math.pi / 2), atol=1e-12
    )
    np.testing.assert_allclose(
        fs.landing_of(north, "right", L, 0.0, d, 0.0), (0.84, 2.2, 0.1, math.pi / 2), atol=1e-12
    )
    west = (1.0, 1.0, 0.0, math.pi)
    psi = 0.3
    got = fs.landing_of(west, "right", L, psi, d, 0.0)
    h = math.pi + psi / 2  # the mean heading; right stance: the left foot lands 2d left
    want = (
        1.0 + L * math.cos(h) - 2 * d * math.sin(h),
        1.0 + L * math.sin(h) + 2 * d * math.cos(h),
    )
    np.testing.assert_allclose(got, (*want, 0.0, math.pi + psi), atol=1e-12)


# -- hand-built grids ------------------------------------------------------------------------
def _ground(z: np.ndarray, res: float = 0.02, **speed) -> walk_terrain.WalkGround:
    terrain = SimpleNamespace(
        resolution=res, bumps=[], ditches=[], roughness=SimpleNamespace(amplitude=0.0)
    )
    cfg = SimpleNamespace(
        terrain=terrain, grid_shape=z.shape, heightmap=z, seed=0, speed=SpeedConfig(**speed)
    )
    return walk_terrain.build(cfg)


def test_speed_map_by_hand() -> None:
    """F = 1 / ((1 + (|grad| / g)^2)(1 + sv / v)(1 + (dh / h)^2)); stepped-over cells 0.3."""
    ny, nx = 30, 40
    x = np.arange(nx) * 0.02
    z = np.tile(0.05 * x, (ny, 1))  # a plane of gradient 0.05 (sv = 0)
    g = _ground(z)
    cfg = SimpleNamespace(speed=SpeedConfig())
    F = fs.speed_map(g, cfg)
    rel = z - g.h_start
    want = 1.0 / ((1 + (0.05 / 0.1) ** 2) * (1 + (rel / 0.05) ** 2))
    np.testing.assert_allclose(F[5:-5, 5:-5], want[5:-5, 5:-5], rtol=1e-9)
    # a narrow crack (stepped over) is slow, a wide deep pit is masked, speed never below 1e-3
    z2 = np.zeros((ny, nx))
    z2[:, 20] = -0.3
    z2[5:15, 5:15] = -0.3
    g2 = _ground(z2)
    F2 = fs.speed_map(g2, cfg)
    assert F2[20, 20] == fs.STEP_OVER_SPEED and F2[20, 19] == fs.STEP_OVER_SPEED
    # a wide deep pit is an obstacle (masked later), slow by its depth; its walls at the floor
    assert g2.obstacle[10, 10] and g2.h_start == 0.0
    assert F2[10, 10] == pytest.approx(1 / (1 + (0.3 / 0.05) ** 2))
    assert F2[10, 5] == fs.MIN_SPEED
    assert F2[25, 30] == pytest.approx(1.0)
    rough = _ground(z2, variance=0.5)
    assert np.all(fs.speed_map(rough, cfg) >= fs.MIN_SPEED)


def test_arrival_time_on_flat_ground_is_the_distance_to_the_goal_disk() -> None:
    """F = 1: T(x) = |x - goal| - radius (fast marching, to a cell); masked on obstacles."""
    z = np.zeros((41, 61))
    z[30:36, 10:16] = -0.3  # a pit 12 cm wide: an obstacle
    g = _ground(z)
    cfg = SimpleNamespace(goal=(0.2, 0.2), speed=SpeedConfig(goal_radius=0.05))
    T = fs.arrival_time(g, cfg, speed=np.ones(g.shape))
    X, Y = np.meshgrid(np.arange(61) * 0.02, np.arange(41) * 0.02)
    want = np.hypot(X - 0.2, Y - 0.2) - 0.05
    free = ~g.obstacle & (want > 0.1) & (Y < 0.5)
    np.testing.assert_allclose(np.ma.filled(T, np.nan)[free], want[free], atol=0.005)
    # a source disk never smaller than 1.5 cells
    tiny = SimpleNamespace(goal=(0.2, 0.2), speed=SpeedConfig(goal_radius=0.01))
    T_tiny = fs.arrival_time(g, tiny, speed=np.ones(g.shape))
    np.testing.assert_allclose(np.ma.filled(T_tiny, np.nan)[free], want[free] + 0.02, atol=0.005)
    assert np.ma.getmaskarray(T)[32, 12]
    # half the speed: twice the time
    slow = fs.arrival_time(g, cfg, speed=np.full(g.shape, 0.5))
    np.testing.assert_allclose(np.ma.filled(slow, 0)[free], 2 * np.ma.filled(T, 0)[free])
    # the default speed map is used without one
    dflt = fs.arrival_time(g, cfg)
    np.testing.assert_allclose(
        np.ma.filled(dflt, 0)[free],
        np.ma.filled(fs.arrival_time(g, cfg, fs.speed_map(g, cfg)), 0)[free],
    )


def test_descend_goes_west_down_the_arrival_time_to_the_goal() -> None:
    """Flat ground, start east of the goal: a path from the start, straight (within a cell)
    to within tol of the goal, resampled every two cells, T falling along it."""
    z = np.zeros((41, 81))
    g = _ground(z)
    start, goal = (1.4, 0.3), (0.2, 0.3)
    cfg = SimpleNamespace(goal=goal, speed=SpeedConfig())
    T = fs.arrival_time(g, cfg, speed=np.ones(g.shape))
    path = fs.descend(T, g, start, goal, 0.05)
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert steps.max() <= 0.045 and steps.min() >= 0.035
    assert np.all(np.diff(path[:, 0]) < 0)  # west all the way
    u = np.array(goal) - np.array(start)
    n = np.array([-u[1], u[0]]) / np.linalg.norm(u)
    assert np.abs((path - start) @ n).max() < 0.021
    t = np.ma.filled(T, np.nan)
    outside = [p for p in path if math.dist(p, goal) > 0.06]  # the wave's source disk
    along = np.array([t[g.cell(p)] for p in outside])
    assert len(outside) > 20 and np.all(np.diff(along) < 0)
    short = fs._resample(np.array([[0.0, 0.0], [0.1, 0.0]]), 0.04)
    np.testing.assert_allclose(short, [[0, 0], [0.05, 0], [0.1, 0]])
    # shorter than the spacing: its two ends
    np.testing.assert_allclose(
        fs._resample(np.array([[0, 0], [0.0, 0.03]]), 0.04), [[0, 0], [0, 0.03]]
    )


def test_descend_and_the_planner_say_why_they_fail() -> None:
    """A start the wave never reaches, a pit in T, no foothold, too many steps: PlanningError."""
    z = np.zeros((30, 30))
    g = _ground(z)
    T = np.ma.MaskedArray(np.ones((30, 30)), mask=np.zeros((30, 30), bool))
    T.mask[10, 10] = True
    with pytest.raises(fs.PlanningError, match="never reaches"):
        fs.descend(T, g, (0.2, 0.2), (0.4, 0.4), 0.05)
    pit = np.ma.MaskedArray(np.ones((30, 30)))
    with pytest.raises(fs.PlanningError, match="pit"):
        fs.descend(pit, g, (0.2, 0.2), (0.5, 0.5), 0.05)
    path = _west_s_curve()
    cfg = parse_scenario(
        _bumpy_yaml(path[0], path[-1], seed=7, extra="footsteps: {max_steps: 5}\n")
    )
    ground = walk_terrain.build(cfg)
    with pytest.raises(fs.PlanningError, match="not reached in 5 steps"):
        fs.plan_footsteps(ground, cfg, path)
    # a path across a wide pit: no foothold within reach
    cfg2 = parse_scenario(_bumpy_yaml(path[0], path[-1], seed=7))
    import dataclasses

    band = np.abs(np.arange(ground.shape[1]) * 0.02 - 2.2) < 0.2
    walled = dataclasses.replace(ground, obstacle=ground.obstacle | band[None, :])
    with pytest.raises(fs.PlanningError, match=r"step \d+: no steppable foothold.*on an obstacle"):
        fs.plan_footsteps(walled, cfg2, path)


def test_sole_ok_by_hand() -> None:
    """'' on a plane (tilted too); off the terrain; on an obstacle; ground off the sole's plane."""
    ny, nx = 51, 51
    X, Y = np.meshgrid(np.arange(nx) * 0.02, np.arange(ny) * 0.02)
    foot = SimpleNamespace(l_ab=0.06, l_af=0.12, l_fw=0.1)
    tilted = _ground(0.1 * X + 0.05 * Y)
    assert fs.sole_ok(tilted, foot, (0.5, 0.5, 0.0, 0.7), 0.005) == ""
    assert fs.sole_ok(tilted, foot, (0.95, 0.5, 0.0, 0.0), 0.005) == "off the terrain"
    assert fs.sole_ok(tilted, foot, (0.5, 0.03, 0.0, 0.0), 0.005) == "off the terrain"
    assert fs.sole_ok(tilted, foot, (0.5, 0.97, 0.0, 0.0), 0.005) == "off the terrain"
    assert fs.sole_ok(tilted, foot, (0.03, 0.5, 0.0, 0.0), 0.005) == "off the terrain"
    # facing west the toes reach x - 0.12
    assert fs.sole_ok(tilted, foot, (0.1, 0.5, 0.0, math.pi), 0.005) == "off the terrain"
    assert fs.sole_ok(tilted, foot, (0.15, 0.5, 0.0, math.pi), 0.005) == ""
    # facing north the toes reach y + 0.12, the heel y - 0.06
    assert fs.sole_ok(tilted, foot, (0.5, 0.9, 0.0, math.pi / 2), 0.005) == "off the terrain"
    assert fs.sole_ok(tilted, foot, (0.5, 0.07, 0.0, math.pi / 2), 0.005) == ""
    # touching the terrain's edges is on it
    assert fs.sole_ok(tilted, foot, (0.06, 0.5, 0.0, 0.0), 0.005) == ""
    assert fs.sole_ok(tilted, foot, (0.88, 0.5, 0.0, 0.0), 0.005) == ""
    assert fs.sole_ok(tilted, foot, (0.5, 0.95, 0.0, 0.0), 0.005) == ""
    z = np.zeros((ny, nx))
    z[:, 30] = 0.01  # a 1 cm ridge one cell wide
    ridge = _ground(z)
    assert fs.sole_ok(ridge, foot, (0.6, 0.5, 0.0, 0.0), 0.02) == ""
    why = fs.sole_ok(ridge, foot, (0.6, 0.5, 0.0, 0.0), 0.005)
    assert why.startswith("ground ") and why.endswith("mm off the sole's plane")
    assert 1 <= int(why.split()[1]) <= 10  # of a 1 cm ridge
    assert fs.sole_ok(ridge, foot, (0.3, 0.5, 0.0, 0.0), 0.005) == ""
    z[20:31, 20:31] = -0.5
    pit = _ground(z)
    assert fs.sole_ok(pit, foot, (0.5, 0.5, 0.0, 0.0), 0.005) == "on an obstacle"


def test_footsteps_step_over_a_crack_west_bound_and_never_into_it() -> None:
    """biped_ditch walked the other way (east to west) down its own wavefront: no sole over
    the crack or the ditch, one long step across, the goal reached."""
    from pathlib import Path

    from sim.core.scenario import load_scenario

    ditch = Path(__file__).resolve().parents[3] / "scenarios" / "biped_ditch.yaml"
    cfg = load_scenario(ditch, ["start=[2.5, 1.0]", "goal=[0.5, 0.9]"])
    g = walk_terrain.build(cfg)
    path = fs.descend(fs.arrival_time(g, cfg), g, cfg.start, cfg.goal, 0.1)
    assert path[0, 0] > path[-1, 0] + 1.5
    plan = fs.plan_footsteps(g, cfg, path)
    for s in plan.steps:
        pts = _sole_points(s.landing, cfg.robot.foot)
        depth = np.array([g.h_start - _bilinear(g.heights, 0.02, p) for p in pts])
        assert depth.max() < 0.02, s
    crossing = [s for s in plan.steps if (s.stance[0] - 1.47) * (s.landing[0] - 1.47) < 0]
    assert len(crossing) == 1 and crossing[0].length > 0.2
    assert plan.rejected > 0


def _flat_cfg(start, goal, footsteps: str):
    return parse_scenario(
        "name: t\nkind: biped_walk\nterrain: {size: [3.0, 2.0]}\n"
        f"start: [{start[0]}, {start[1]}]\ngoal: [{goal[0]}, {goal[1]}]\nfootsteps: {footsteps}\n"
    )


@pytest.mark.parametrize(
    ("footsteps", "lengths"),
    [
        # the last step shortened towards the goal, but by at most max_change
        ("{goal_tol: 0.05}", [0.16, 0.16, 0.16, 0.16, 0.10]),
        # the nominal length is the longest one
        ("{goal_tol: 0.05, step_length: 0.2, max_step: 0.2}", [0.2, 0.2, 0.2, 0.14]),
        # without max_change the shortest reaching step
        ("{goal_tol: 0.05, max_change: 0.2}", [0.16, 0.16, 0.16, 0.16, 0.08]),
    ],
)
def test_a_straight_walk_east_counted_by_hand(footsteps, lengths) -> None:
    """Start (0.5, 1), goal (1.2, 1): feet alternate 2d apart, each landing one step ahead,
    the walk stops at the first centre within goal_tol; nothing refused on flat ground."""
    cfg = _flat_cfg((0.5, 1.0), (1.2, 1.0), footsteps)
    g = walk_terrain.build(cfg)
    path = np.column_stack([np.linspace(0.5, 1.2, 36), np.full(36, 1.0)])
    plan = fs.plan_footsteps(g, cfg, path)
    assert [s.length for s in plan.steps] == pytest.approx(lengths)
    assert plan.start_pose == pytest.approx((0.5, 1.0 + D, 0.0, 0.0))
    assert plan.rear == pytest.approx((0.5 - cfg.footsteps.step_length, 1.0 - D, 0.0, 0.0))
    x = 0.5 + np.cumsum(lengths)
    for k, s in enumerate(plan.steps):
        y = 1.0 - D if k % 2 == 0 else 1.0 + D
        assert s.landing == pytest.approx((x[k], y, 0.0, 0.0))
        assert s.turn == 0.0 and s.rise == 0.0 and s.terrain == "flat"
    assert plan.rejected == 0 and plan.notes == []
    assert abs(x[-1] - 1.2) <= 0.05 < abs(x[-2] - 1.2)


@pytest.mark.parametrize(("lookahead", "turn"), [(0.35, -0.2), (1.0, 0.0)])
def test_the_first_step_aims_at_the_path_point_a_lookahead_ahead(lookahead, turn) -> None:
    """A four-point bent path: the start heading points at its last point (fewer than six);
    the first step turns towards the point `lookahead` along the path (clipped to max_turn),
    the last point when the path is shorter."""
    path = np.array([(0.5, 1.0), (0.7, 1.0), (0.75, 1.3), (0.8, 1.6)])
    g = walk_terrain.build(_flat_cfg(path[0], path[-1], "{}"))
    heading = math.atan2(0.6, 0.3)
    cfg2 = _flat_cfg(path[0], path[-1], f"{{lookahead: {lookahead}, goal_tol: 0.62}}")
    first = fs.plan_footsteps(g, cfg2, path).steps[0]
    assert first.stance[3] == pytest.approx(heading)
    assert first.turn == pytest.approx(turn)
    if turn:  # towards (0.75, 1.3), 0.231 rad to the right, clipped
        assert math.atan2(0.3, 0.25) - heading < -0.2


def test_the_sole_grid_spans_the_sole() -> None:
    """7 x 5 points from heel to toe and side to side, in the sole's own frame."""
    U, V = fs._sole_grid(0.05, 0.1, 0.08)
    assert U.shape == V.shape == (35,)
    np.testing.assert_allclose(sorted(set(np.round(U, 12))), np.linspace(-0.05, 0.1, 7), atol=1e-12)
    np.testing.assert_allclose(
        sorted(set(np.round(V, 12))), np.linspace(-0.04, 0.04, 5), atol=1e-12
    )
    np.testing.assert_allclose(U[:7], np.linspace(-0.05, 0.1, 7))
    np.testing.assert_allclose(V[:7], -0.04)


def _plain_cfg(start, goal, **footsteps):
    """What plan_footsteps reads of a walk config, unvalidated (hand-built grids)."""
    from sim.kinds.biped.config import Robot
    from sim.kinds.biped.walk.config import FootstepConfig

    return SimpleNamespace(
        footsteps=FootstepConfig(**footsteps),
        robot=Robot(),
        gait=SimpleNamespace(foot_spacing=None),
        start=start,
        goal=goal,
    )


def test_on_a_slope_every_step_rises_by_the_plane_and_never_turns() -> None:
    """A plane rising 10 % westwards (and 2 % northwards), a path west that bends: every step
    is a slope step, its rise the plane's height difference, no turn (the gait turns on flat
    ground only), its slope descriptor atan(rise / L)."""
    ny, nx = 101, 151
    X, Y = np.meshgrid(np.arange(nx) * 0.02, np.arange(ny) * 0.02)
    g = _ground(0.1 * (3.0 - X) + 0.02 * Y, max_depth=1.0)  # no part is "deep"
    s = np.linspace(0.0, 1.2, 61)
    path = np.column_stack([2.5 - s, 0.8 + 0.3 * np.clip(s - 0.6, 0, None)])
    cfg = _plain_cfg(tuple(path[0]), tuple(path[-1]))
    plan = fs.plan_footsteps(g, cfg, path)
    assert plan.path is path and len(plan.steps) > 4
    for st in plan.steps:
        (x0, y0, _, _), (x1, y1, z1, _) = st.stance, st.landing
        assert st.terrain == "slope" and st.turn == 0.0
        assert z1 == pytest.approx(0.1 * (3.0 - x1) + 0.02 * y1, abs=1e-9)
        assert st.rise == pytest.approx(0.1 * (x0 - x1) + 0.02 * (y1 - y0), abs=1e-9)
        assert st.descriptors == pytest.approx((math.atan2(st.rise, st.length), 0, 0, st.length))


def test_a_start_at_the_goal_plans_no_step() -> None:
    """Already within goal_tol: no step, the start pose is the first stance."""
    g = _ground(np.zeros((60, 60)))
    path = np.array([[0.5, 0.5], [0.6, 0.5]])
    plan = fs.plan_footsteps(g, _plain_cfg((0.5, 0.5), (0.6, 0.5)), path)
    assert plan.steps == [] and plan.start_pose == pytest.approx((0.5, 0.5 + D, 0.0, 0.0))


def test_refused_footholds_are_counted_and_located(monkeypatch) -> None:
    """plan.rejected counts every refused candidate; a walk with no foothold names the stance
    it is stuck at."""
    refusals = []
    sole_ok = fs.sole_ok

    def counting(*args):
        why = sole_ok(*args)
        refusals.extend([why] if why else [])
        return why

    monkeypatch.setattr(fs, "sole_ok", counting)
    z = np.zeros((60, 120))
    z[:, 57] = -0.3  # a crack one cell wide across the way: stepped over
    g = _ground(z)
    path = np.column_stack([np.linspace(0.5, 1.8, 66), np.full(66, 0.6)])
    plan = fs.plan_footsteps(g, _plain_cfg((0.5, 0.6), (1.8, 0.6), max_step=0.3), path)
    assert len(refusals) > 0 and plan.rejected == len(refusals)
    z[:, 50:70] = -0.3  # 40 cm: too wide
    with pytest.raises(fs.PlanningError) as err:
        fs.plan_footsteps(_ground(z), _plain_cfg((0.5, 0.6), (1.8, 0.6), max_step=0.3), path)
    msg = str(err.value)
    x, y = (float(v) for v in msg.split("within reach of (")[1].split(")")[0].split(", "))
    assert 0.8 < x < 1.0  # stuck before the trench at 1.0 m
    assert y == pytest.approx(0.6 + D) or y == pytest.approx(0.6 - D)
    assert "(lengths 0.08..0.30 m; " in msg


def test_the_walk_stops_at_a_centre_exactly_goal_tol_away() -> None:
    """Arrived means within goal_tol, the bound included."""
    cfg = _flat_cfg((0.5, 1.0), (1.2, 1.0), "{goal_tol: 0.05}")
    g = walk_terrain.build(cfg)
    path = np.column_stack([np.linspace(0.5, 1.2, 36), np.full(36, 1.0)])
    plan = fs.plan_footsteps(g, cfg, path)
    x, y, _, yaw = plan.steps[2].landing  # a right foot: the centre is d to its left
    centre = np.array([x, y]) + (-D) * np.array([math.sin(yaw), -math.cos(yaw)])
    tol = float(np.linalg.norm(centre - np.asarray(cfg.goal, float)))
    exact = cfg.model_copy(update={"footsteps": cfg.footsteps.model_copy(update={"goal_tol": tol})})
    assert len(fs.plan_footsteps(g, exact, path).steps) == 3


@pytest.mark.parametrize(
    ("start", "goal"),
    [
        ((0.2, 0.0), (0.02, 0.0)),  # west along the bottom row
        ((0.0, 0.16), (0.2, 0.16)),  # east along the top row
        ((0.0, 0.02), (0.0, 0.16)),  # north along the left column
        ((0.22, 0.14), (0.22, 0.0)),  # south along the right column
        ((0.2, 0.0), (0.04, 0.16)),  # diagonally north-west to the corner region
    ],
)
def test_descend_walks_the_grid_edges_down_a_hand_made_arrival_time(start, goal) -> None:
    """T = the distance to the goal (given, no fast marching): the path runs along the grid's
    edge rows and columns (all 8 moves, none off the grid) to the goal."""
    g = _ground(np.zeros((9, 12)))
    X, Y = np.meshgrid(np.arange(12) * 0.02, np.arange(9) * 0.02)
    T = np.ma.MaskedArray(np.hypot(X - goal[0], Y - goal[1]))
    path = fs.descend(T, g, start, goal, 0.005)
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    u = np.subtract(goal, start) / np.linalg.norm(np.subtract(goal, start))
    off = (path - start) @ np.array([-u[1], u[0]])
    assert np.abs(off).max() < (0.021 if 0 not in u else 1e-12)


def test_descend_goes_round_an_obstacle_and_locates_a_pit() -> None:
    """A wall between start and goal: the path down the fast-marching time goes round it (it
    does not stop early, nor cross it); a pit in T is reported where it is."""
    z = np.zeros((50, 50))
    z[20:24, 5:35] = -0.5  # a deep trench 8 cm wide, 60 cm long: an obstacle
    g = _ground(z)
    assert g.obstacle[21, 20]
    start, goal = (0.41, 0.205), (0.4, 0.7)
    cfg = SimpleNamespace(goal=goal, speed=SpeedConfig())
    path = fs.descend(fs.arrival_time(g, cfg, speed=np.ones(g.shape)), g, start, goal, 0.08)
    assert tuple(path[0]) == start
    across = path[(path[:, 1] > 0.39) & (path[:, 1] < 0.47)]
    assert len(across) > 0 and np.all(across[:, 0] > 0.68)  # round the wall's east end
    pit = np.ma.MaskedArray(np.ones((30, 30)))
    with pytest.raises(fs.PlanningError, match=r"pit at \(0\.20, 0\.30\)"):
        fs.descend(pit, _ground(np.zeros((30, 30))), (0.2, 0.3), (0.5, 0.5), 0.05)
