"""swarm_capture: the placement GA settles on N = 4, and the Exudyn capture of the moving
object works by contact alone (real Exudyn; the whole module takes a few seconds)."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from bridge import schemas
from optim.ga import run_ga
from optim.operators import RangeOnesCrossover, RangeOnesMutation, RangeOnesSampling
from sim.core import registry
from sim.core.kind import Simulated
from sim.core.scenario import ScenarioError, load_scenario, parse_scenario
from sim.kinds.swarm.kind import SwarmCaptureKind

ROOT = Path(__file__).resolve().parents[3]
CAPTURE = ROOT / "scenarios" / "swarm_capture.yaml"
PENETRATION_TOL = 2e-3  # m; contact stiffness 1e5 N/m: 20 N of push is 0.2 mm


@cache
def solved(overrides: tuple[str, ...] = ()) -> tuple[SwarmCaptureKind, dict]:
    config = load_scenario(CAPTURE, list(overrides))
    kind = SwarmCaptureKind(config)
    res = run_ga(
        kind.problem,
        population=config.ga.population,
        generations=config.ga.generations,
        seed=config.seed,
    )
    assert res.feasible[0]
    return kind, kind.problem.decode(res.X[0])


@cache
def simulated() -> tuple[SwarmCaptureKind, Simulated]:
    kind, solution = solved()
    return kind, kind.simulate(solution, 0, 0.0)


# ------------------------------------------------------------------------------- GA


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_ga_settles_on_four_robots(seed):
    kind, _ = solved((f"seed={seed}",))
    res = run_ga(kind.problem, population=60, generations=60, seed=seed)
    assert int(res.X[0].sum()) == 4
    assert res.feasible[0]
    # balanced: two robots turn the object each way
    m = kind.problem.boundary.points[res.X[0], 0] * kind.problem.boundary.normals[res.X[0], 1]
    m -= kind.problem.boundary.points[res.X[0], 1] * kind.problem.boundary.normals[res.X[0], 0]
    assert (m > 0).sum() == 2 and (m < 0).sum() == 2


def test_ga_respects_a_range_without_four():
    _, solution = solved(("robots.min=5", "robots.max=7"))
    assert 5 <= solution["robots"]["count"] <= 7


@pytest.mark.slow
def test_objective_prefers_four_over_more():
    """The lecture's f: the best closure with 6 robots scores below the GA's 4."""
    kind, solution = solved()
    problem = kind.problem
    idx = np.array(solution["candidates"])
    f4 = problem.quality(problem.boundary.points[idx][None], problem.boundary.normals[idx][None])
    # six robots: the four plus two balanced extra (one each way)
    rng = np.random.default_rng(0)
    X = np.zeros((4000, problem.n_var), bool)
    for row in X:
        row[rng.choice(problem.n_var, 6, replace=False)] = True
    ev = problem.evaluate(X)
    assert ev.F[ev.feasible, 0].max() < f4[0]


def test_range_operators_keep_the_count():
    class P:
        n_var = 30

    rng = np.random.default_rng(1)
    X = RangeOnesSampling(3, 8)._do(P, 200, random_state=rng)
    c = X.sum(axis=1)
    assert c.min() >= 3 and c.max() <= 8 and len(set(c)) > 3
    kids = RangeOnesCrossover(3, 8)._do(P, np.stack([X[:100], X[100:]]), random_state=rng)
    assert kids.shape == (2, 100, 30)
    kc = kids.sum(axis=2)
    assert kc.min() >= 3 and kc.max() <= 8
    M = RangeOnesMutation(3, 8)._do(P, X, random_state=rng)
    assert M.sum(axis=1).min() >= 3 and M.sum(axis=1).max() <= 8


# ------------------------------------------------------------------------------- Exudyn


@pytest.mark.slow
def test_capture_is_reached():
    _, sim = simulated()
    s = sim.summary
    assert s["solver_ok"]
    assert s["captured"] and 2.0 < s["capture_time"] < 15.0
    assert sim.duration >= s["capture_time"]


@pytest.mark.slow
def test_no_interpenetration_over_the_run():
    _, sim = simulated()
    pen = sim.summary["max_penetration"]
    assert max(pen.values()) < PENETRATION_TOL
    assert sim.summary["min_obstacle_gap"] > 0.0


def test_robots_hold_the_object_after_capture():
    _, sim = simulated()
    states = [f.data for f in sim.frames if f.topic == "/swarm_capture/state"]
    t_cap = sim.summary["capture_time"]
    after = [s for s in states if s["t"] > t_cap]
    assert after, "the run continues after the capture"
    for s in after:
        assert all(r["gap"] < 0.01 for r in s["robots"])
    xy = np.array([s["object"]["pose"][:2] for s in after])
    assert np.ptp(xy, axis=0).max() < 0.05  # held: the object hardly moves any more


def test_state_frames_carry_the_contract():
    kind, sim = simulated()
    topics = {f.topic for f in sim.frames}
    assert {"/swarm_capture/state", "/scene", "/log"} <= topics
    state = next(f.data for f in sim.frames if f.topic == "/swarm_capture/state")
    assert {"t", "phase", "object", "robots", "obstacles"} <= set(state)
    for f in sim.frames:
        if f.topic == "/swarm_capture/state":
            assert f.schema == "cosim.SwarmState"
            assert not schemas.errors("cosim.SwarmState", f.data)
    assert len(state["object"]["pose"]) == 3
    r = state["robots"][0]
    assert {"id", "pose", "wheel_speeds", "active"} <= set(r)
    assert len(r["pose"]) == 3 and len(r["wheel_speeds"]) == 2
    assert state["obstacles"][0]["radius"] == 0.25
    lim = kind.config.robots.max_wheel_speed
    speeds = [
        w
        for f in sim.frames
        if f.topic == "/swarm_capture/state"
        for rb in f.data["robots"]
        for w in rb["wheel_speeds"]
    ]
    assert max(abs(w) for w in speeds) <= lim + 1e-9
    scene = next(f.data for f in sim.frames if f.topic == "/scene")
    ids = {e["id"] for e in scene["entities"]}
    assert {"object", "expanded_boundary", "robots", "projected_images", "obstacles"} <= ids
    phases = [f.data["phase"] for f in sim.frames if f.topic == "/swarm_capture/state"]
    assert phases[0] == "approach" and "close_in" in phases and phases[-1] == "captured"


def test_describe_reports_the_robots():
    kind, sim = simulated()
    d = kind.describe()
    assert d["robots"]["count"] == 4 and len(d["robots"]["places"]) == 4
    assert d["capture_time"] == sim.summary["capture_time"]


@pytest.mark.slow
def test_same_seed_same_run():
    kind, solution = solved()
    a = kind.run_mission(kind._places(solution))
    b = SwarmCaptureKind(kind.config).run_mission(kind._places(solution))
    assert a.records == b.records and a.summary == b.summary


@pytest.mark.slow
def test_injected_controller_drives_the_robots():
    kind, solution = solved(("sim.duration=1.0",))
    seen = []

    def still(step, t, obs):
        seen.append((step, obs["phase"], sorted(obs["robots"])))
        return {rid: [0.0, 0.0] for rid in obs["robots"]}

    k = SwarmCaptureKind(kind.config)
    res = k.run_mission(k._places(solution), controller=still)
    assert seen[0] == (0, "approach", ["r0", "r1", "r2", "r3"])
    assert len(seen) == 20  # 20 Hz for 1 s
    first, last = res.records[0]["robots"], res.records[-1]["robots"]
    for a, b in zip(first, last, strict=True):
        assert np.allclose(a["pose"], b["pose"], atol=1e-6)


def test_registry_knows_the_kinds():
    for kind in ("swarm_capture", "push", "capture_and_push"):
        assert registry.kind_class(kind) is not None


# ------------------------------------------------------------------------------- bad input

GOOD = """\
name: t
kind: swarm_capture
object:
  shape: {shape: rectangle, width: 0.6, height: 0.4}
robots:
  min: 3
  max: 8
  radius: 0.1
obstacles:
  - {radius: 0.25, center: [0.5, 0.8], orbit: 0.9, speed: 0.25}
"""
PUSH = """\
name: t
kind: push
object:
  shape: {shape: rectangle, width: 0.6, height: 0.4}
robots: {min: 4, max: 4}
goal:
  position: [1.0, 0.5]
"""

BAD = [
    (
        "more robots than the places take",
        GOOD.replace("min: 3\n  max: 8", "min: 9\n  max: 9"),
        "6:8: robots.min",
        "at most 8 robots",
    ),
    (
        "orbit and waypoints",
        GOOD.replace("orbit: 0.9,", "orbit: 0.9, waypoints: [[1, 1]],"),
        "10:47: obstacles[0].orbit",
        "either an orbit or waypoints",
    ),
    (
        "waypoint loop leaves the arena",
        GOOD.replace("orbit: 0.9,", "waypoints: [[1, 1], [6, 0]],"),
        "10:28: obstacles[0].center",
        "leaves the arena",
    ),
    (
        "negative robot radius",
        GOOD.replace("radius: 0.1", "radius: -0.1"),
        "8:11: robots.radius",
        "greater than 0",
    ),
    (
        "negative obstacle radius",
        GOOD.replace("radius: 0.25", "radius: -0.25"),
        "10:14: obstacles[0].radius",
        "greater than 0",
    ),
    (
        "robots do not fit",
        GOOD.replace("radius: 0.1", "radius: 0.5").replace("min: 3", "min: 6"),
        "6:8: robots.min",
        "do not fit around the object",
    ),
    (
        "unreachable goal",
        PUSH.replace("[1.0, 0.5]", "[12.0, 0.5]"),
        "7:13: goal.position",
        "unreachable",
    ),
    (
        "goal on a standing obstacle",
        PUSH + "obstacles:\n  - {radius: 0.4, center: [1.2, 0.5]}\n",
        "7:13: goal.position",
        "standing obstacle 0",
    ),
    (
        "goal at the wall",
        PUSH.replace("[1.0, 0.5]", "[4.8, 0.5]"),
        "7:13: goal.position",
        "unreachable",
    ),
    ("max below min", GOOD.replace("max: 8", "max: 2"), "7:8: robots.max", "at least robots.min"),
    (
        "too few for closure",
        GOOD.replace("min: 3", "min: 2").replace("max: 8", "max: 3"),
        "7:8: robots.max",
        "at least 4",
    ),
    (
        "obstacle outside",
        GOOD.replace("center: [0.5, 0.8]", "center: [4.9, 0.8]"),
        "10:28: obstacles[0].center",
        "leaves the arena",
    ),
]


@pytest.mark.parametrize(("what", "text", "where", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_inputs_give_located_errors(what, text, where, fragment):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "s.yaml")
    messages = [str(i) for i in info.value.issues]
    assert any(m.startswith(f"s.yaml:{where}:") and fragment in m for m in messages), messages


def test_good_inputs_parse():
    parse_scenario(GOOD)
    parse_scenario(PUSH)
    for name in ("swarm_capture", "push_to_goal", "capture_and_push"):
        load_scenario(ROOT / "scenarios" / f"{name}.yaml")


@pytest.mark.slow
def test_refinement_improves_and_still_captures():
    from optim.refine import refine

    kind, _ = solved()
    problem = kind.problem
    res = run_ga(problem, population=60, generations=60, seed=kind.config.seed)
    nlp = problem.refinement(res.X[0])
    ref = refine(nlp, problem.objectives)
    assert ref.feasible and ref.F[0] >= res.F[0, 0]
    assert ref.decoded["robots"]["count"] == 4
    sim = kind.simulate(ref.decoded, 0, 0.0)
    assert sim.summary["captured"]


def test_static_frames_carry_the_outline():
    import json

    kind, _ = solved()
    (frame,) = kind.static_frames()
    meta = {m["key"]: m["value"] for m in frame.data["entities"][0]["metadata"]}
    assert np.allclose(json.loads(meta["object_vertices"]), kind.config.object.vertices)
    assert float(meta["robot_radius"]) == kind.config.robots.radius


def test_scene_and_log_frames_validate_against_foxglove_schemas():
    from bridge import schemas

    kind, sim = simulated()
    frames = kind.static_frames() + [f for f in sim.frames if f.topic in ("/scene", "/log")][:50]
    for f in frames:
        assert schemas.errors(f.schema, f.data) == [], f.topic


def test_obstacle_on_a_waypoint_loop_visits_its_points():
    from sim.kinds.swarm.motion import obstacle_motion

    cfg = parse_scenario(
        GOOD.replace("orbit: 0.9,", "waypoints: [[1.5, 0.8], [1.5, 1.8]],"), "t.yaml"
    )
    ob = cfg.obstacles[0]
    motion = obstacle_motion(ob)
    p0, v0 = motion.state(0.0)
    assert np.allclose(p0, [0.5, 0.8]) and np.allclose(v0, [0.25, 0.0])
    loop = 1.0 + 1.0 + np.hypot(1.0, 1.0)
    back, _ = motion.state(loop / 0.25)
    assert np.allclose(back, [0.5, 0.8], atol=1e-9)
    up, _ = motion.state(1.5 / 0.25)
    assert np.allclose(up, [1.5, 1.3])


@pytest.mark.slow
def test_frames_stream_while_the_simulation_runs(monkeypatch):
    import sim.kinds.swarm.mission as sm

    kind, solution = solved()
    missions: list = []
    original = sm.Mission.__init__

    def spy(self, *args, **kwargs):
        original(self, *args, **kwargs)
        missions.append(self)

    monkeypatch.setattr(sm.Mission, "__init__", spy)
    seen: list = []  # (topic, records the running mission has made when the frame came)
    sim = kind.simulate(
        solution, 0, 0.0, lambda f: seen.append((f.topic, len(missions[-1].records)))
    )
    states = [n for topic, n in seen if topic == "/swarm_capture/state"]
    assert states == list(range(1, len(states) + 1))  # one per record, as it is made
    assert {f.topic for f in sim.frames} == {"/log"}  # the log lines follow the run
    whole = [f for f in kind.simulate(solution, 0, 0.0).frames if f.topic != "/log"]
    assert len(whole) == len(seen)
