"""A foot's contact switched off while it cannot reach the ground (`verify.contact_parking`):
the highest ground over a box against closed forms (plane, slope, a stair's riser), the
decision for a foot at rest, rising and sinking, and real walks: parked or not, the same work,
and no parked foot ever reaches into the ground; parking a foot that touches is caught."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped import energy as we
from sim.kinds.biped import exudyn_model as em
from sim.kinds.biped.exudyn_model import TerrainTop, make_ground, parked_feet, walk
from tools.biped_optimise import optimise_step

pytestmark = pytest.mark.xdist_group("test_walk_contact_parking")

TINY = ["seed=2", "ga.population=24", "ga.generations=15", "refine.max_iter=60"]


def _ground(terrain: str):
    text = f"name: t\nkind: biped\ngait: {{step_length: 0.25}}\nterrain: {terrain}\n"
    config = parse_scenario(text, overrides=TINY)
    return config, make_ground(config, 4)


def test_the_highest_ground_of_a_flat_and_a_sloped_plane_is_at_the_uphill_corner():
    _, flat = _ground("{type: flat}")
    top = TerrainTop(flat.points, flat.triangles)
    assert top.highest(np.array([0.3, -0.1]), np.array([0.5, 0.1])) == pytest.approx(0.0)
    _, slope = _ground("{type: slope, angle: 0.1}")
    top = TerrainTop(slope.points, slope.triangles)
    # z = x tan(0.1): over x in [0.3, 0.5] the highest is at x = 0.5, whatever y
    got = top.highest(np.array([0.3, -0.1]), np.array([0.5, 0.1]))
    assert got == pytest.approx(0.5 * math.tan(0.1), abs=1e-12)
    assert top.highest(np.array([50.0, 50.0]), np.array([51.0, 51.0])) == -math.inf


def test_a_riser_in_the_box_counts_with_its_top():
    config, stairs = _ground("{type: stairs, height: 0.04}")
    top = TerrainTop(stairs.points, stairs.triangles)
    L = config.gait.step_length
    edge = 0.5 * L + stairs.offset  # riser from tread 0 (z = 0) up to tread 1 (z = 0.04)
    assert top.highest(np.array([edge - 0.05, -0.1]), np.array([edge - 0.01, 0.1])) == 0.0
    assert top.highest(np.array([edge - 0.05, -0.1]), np.array([edge + 1e-6, 0.1])) == 0.04


def _foot(z: float, vz: float = 0.0, vx: float = 0.0):
    """Two feet of four spheres (radius 0.01): the left at sphere-bottom height z moving at
    (vx, 0, vz), the right standing on the ground."""
    corners = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.05, 0.05, 0.0], [-0.05, -0.05, 0]])
    left = corners + np.array([0.0, 0.2, z + 0.01])
    right = corners + np.array([0.0, -0.2, 0.01])
    v = np.zeros((8, 3))
    v[:4] = [vx, 0.0, vz]
    return np.concatenate([left, right]), v


def test_a_foot_is_parked_only_when_it_cannot_reach_the_ground_in_the_control_step():
    _, flat = _ground("{type: flat}")
    top, dt, r = TerrainTop(flat.points, flat.triangles), 0.005, 0.01
    assert parked_feet(top, *_foot(0.02), r, dt) == [True, False]
    assert parked_feet(top, *_foot(0.002), r, dt) == [False, False]  # within the margin
    # sinking at 2 m/s from 2 cm: 2 x 2 x 5 ms = 2 cm down, it may land: not parked
    assert parked_feet(top, *_foot(0.02, vz=-2.0), r, dt) == [False, False]
    assert parked_feet(top, *_foot(0.02, vz=+2.0), r, dt) == [True, False]


def test_a_parked_foot_that_touched_is_a_doubt():
    why = we.doubts({"parked_touching": 3})
    assert len(why) == 1 and "switched off" in why[0] and "3 control steps" in why[0]
    assert we.doubts({"parked_touching": 0}) == []


@pytest.fixture(scope="module")
def gait():
    config = parse_scenario("name: t\nkind: biped\n", overrides=[*TINY, "verify.steps=2"])
    return config, optimise_step(config).P


@pytest.mark.slow
def test_parking_walks_the_same_and_never_parks_a_foot_on_the_ground(gait):
    config, P = gait
    parked = walk(config, P).summary
    plain = walk(
        config.model_copy(
            update={"verify": config.verify.model_copy(update={"contact_parking": False})}
        ),
        P,
    ).summary
    assert parked["parked_share"] > 0.15  # the swing foot, a good part of its swing
    assert parked["parked_touching"] == 0 and plain["parked_share"] == 0.0
    assert parked["work_per_step"] == pytest.approx(plain["work_per_step"], rel=1e-3)
    assert parked["distance"] == pytest.approx(plain["distance"], abs=1e-4)
    assert we.doubts(parked) == []


@pytest.mark.slow
def test_parking_a_foot_within_reach_of_the_ground_is_caught(gait, monkeypatch):
    """Planted: a negative margin parks feet 2 cm into their reach; the walk's own trace sees
    a parked foot in the ground and the check fails."""
    config, P = gait
    monkeypatch.setattr(em, "PARK_MARGIN", -0.02)
    s = walk(config, P).summary
    assert s["parked_touching"] > 0
    assert any("switched off" in w for w in we.doubts(s))


def test_on_a_heightmap_the_highest_ground_bounds_the_surface_and_the_grid_agrees():
    """Random boxes on a random heightmap: the surface sampled inside each box is never above
    the highest ground (grid look-up or the pass over triangles), and the grid is no lower
    than the triangles."""
    from types import SimpleNamespace

    from sim.core.heightmap import mesh

    rng = np.random.default_rng(3)
    terrain = SimpleNamespace(heights=rng.uniform(0.0, 0.1, (30, 40)), resolution=0.02)
    m = mesh(terrain, 0.04)
    grid = TerrainTop(m.points, m.triangles, (m.xs, m.ys))
    plain = TerrainTop(m.points, m.triangles)
    lo = rng.uniform([0.0, 0.0], [0.7, 0.5], (200, 2))
    hi = lo + rng.uniform(0.005, 0.15, (200, 2))
    top_grid, top_tri = grid.highest(lo, hi), plain.highest(lo, hi)
    assert np.all(top_grid >= top_tri - 1e-12)
    for b in range(len(lo)):
        pts = rng.uniform(lo[b], np.minimum(hi[b], [m.xs[-1], m.ys[-1]]), (50, 2))
        h, _ = m.height(pts)
        assert h.max() <= top_tri[b] + 1e-12
    assert grid.highest(np.array([5.0, 5.0]), np.array([6.0, 6.0])) == -math.inf


def _falling_point():
    import exudyn as exu
    import exudyn.itemInterface as eii

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    node = mbs.AddNode(eii.NodePoint(referenceCoordinates=[0, 0, 0], initialVelocities=[1, 0, 2]))
    mbs.AddObject(eii.MassPoint(nodeNumber=node, mass=2.0))
    mk = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=node))
    mbs.AddLoad(eii.LoadForceVector(markerNumber=mk, loadVector=[0, 0, -19.62]))
    sensors = we.add_sensors(mbs, node)
    mbs.Assemble()
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 0.5e-3
    ss.timeIntegration.numberOfSteps = 100
    ss.timeIntegration.endTime = 0.1
    ss.timeIntegration.verboseMode = 0
    return sc, mbs, sensors, ss


def test_the_walk_solved_a_control_step_at_a_time_equals_one_solve():
    """The explicit solver run in ten parts (`control()` before each) stores what one run
    stores, once per step (each part's first row repeats the last: the trace drops it), and
    a control that says stop ends the run there: Euler by hand, v(t) = v0 - g t."""
    import exudyn as exu

    euler = exu.DynamicSolverType.ExplicitEuler
    _, mbs, sensors, ss = _falling_point()
    mbs.SolveDynamic(ss, solverType=euler)
    whole = we.read_trace(mbs, sensors, lambda u: np.zeros((len(u), 8, 3)))
    _, mbs, sensors, ss = _falling_point()
    calls = []
    assert em._solve_in_control_steps(mbs, ss, euler, lambda: calls.append(1) or True, 10, 1e-3, 9)
    parts = we.read_trace(mbs, sensors, lambda u: np.zeros((len(u), 8, 3)))
    assert len(calls) == 10 and len(parts.t) == 101 and np.all(np.diff(parts.t) > 0)
    assert np.allclose(parts.u, whole.u, atol=1e-12) and np.allclose(parts.ud, whole.ud)
    assert parts.ud[-1, 2] == pytest.approx(2.0 - 9.81 * 0.1, abs=1e-9)
    _, mbs, sensors, ss = _falling_point()
    assert em._solve_in_control_steps(
        mbs, ss, euler, lambda: len(calls) < 15 and calls.append(1) is None, 10, 1e-3, 9
    )
    stopped = we.read_trace(mbs, sensors, lambda u: np.zeros((len(u), 8, 3)))
    assert stopped.t[-1] == pytest.approx(0.05)
