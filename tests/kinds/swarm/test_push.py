"""push and capture_and_push: the active-set GA, and pushing to the goal in Exudyn."""

from __future__ import annotations

import itertools
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from optim.ga import run_ga
from sim.core.kind import Simulated
from sim.core.scenario import load_scenario
from sim.kinds.swarm.kind import CaptureAndPushKind, PushKind
from sim.kinds.swarm.push_ga import choose_active, evaluate_sets

ROOT = Path(__file__).resolve().parents[3]
PUSH = ROOT / "scenarios" / "push_to_goal.yaml"
BOTH = ROOT / "scenarios" / "capture_and_push.yaml"
# robots only on the long sides (normals +-y): nobody can push towards +x, so they reposition
SIDES_ONLY = ["robots.places=[0.08, 0.22, 0.58, 0.72]", "goal.position=[1.0, -0.6]"]


@cache
def pushed(path: Path = PUSH, overrides: tuple[str, ...] = ()) -> tuple[PushKind, Simulated]:
    config = load_scenario(path, list(overrides))
    cls = PushKind if config.kind == "push" else CaptureAndPushKind
    kind = cls(config)
    solution: dict = {}
    if kind.problem is not None:
        res = run_ga(
            kind.problem,
            population=config.ga.population,
            generations=config.ga.generations,
            seed=config.seed,
        )
        solution = kind.problem.decode(res.X[0])
    return kind, kind.simulate(solution, 0, 0.0)


def states(sim: Simulated, topic: str = "/push/state") -> list[dict]:
    return [f.data for f in sim.frames if f.topic == topic]


# ------------------------------------------------------------------------------- active set


def test_active_set_ga_finds_the_best_set():
    F = np.array([[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])
    M = np.array([-0.65, 0.39, -0.65, 0.39])
    X = np.array(list(itertools.product([0, 1], repeat=4)), bool)
    for ang in np.linspace(-np.pi, np.pi, 9):
        D = np.array([np.cos(ang), np.sin(ang)])
        gain, mom = evaluate_sets(X, D, F, M)
        ok = (mom <= 0.3) & X.any(axis=1)
        best = gain[ok].max() if ok.any() else None
        got = choose_active(D, F, M, 0.3, population=16, generations=8, seed=4)
        if best is not None and best > 1e-9:
            assert got.feasible and got.gain == pytest.approx(best)
    a = choose_active(np.array([1.0, 0.2]), F, M, 0.3, population=16, generations=8, seed=9)
    b = choose_active(np.array([1.0, 0.2]), F, M, 0.3, population=16, generations=8, seed=9)
    assert np.array_equal(a.active, b.active)


# ------------------------------------------------------------------------------- Exudyn


@pytest.mark.slow
def test_push_reaches_the_goal():
    kind, sim = pushed()
    s = sim.summary
    assert s["solver_ok"] and s["reached"]
    assert s["final_distance"] <= kind.config.goal.tolerance
    assert 0.0 < s["push_time"] < 40.0 and s["energy_J"] > 0.0
    assert max(s["max_penetration"].values()) < 2e-3
    d = [st["distance_to_goal"] for st in states(sim)]
    assert d[0] > 2.0 and d[-1] <= kind.config.goal.tolerance


def test_push_switches_active_sets_and_zig_zags():
    _, sim = pushed()
    sets = {tuple(r["active"] for r in st["robots"]) for st in states(sim) if st["phase"] == "push"}
    assert len(sets) >= 2  # the GA changed who pushes along the way
    xy = np.array([st["object"]["pose"][:2] for st in states(sim)])
    heading = np.arctan2(*np.diff(xy[::20], axis=0).T[::-1])
    assert np.ptp(heading) > 0.5  # the path bends
    # a zig-zag: the sideways velocity (across the start-goal line) changes sign repeatedly
    push = [st for st in states(sim) if st["phase"] == "push"]
    p = np.array([st["object"]["pose"][:2] for st in push])
    t = np.array([st["t"] for st in push])
    d = np.asarray(push[-1]["object"]["pose"][:2]) - p[0]
    across = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    side = np.gradient(p, t, axis=0) @ across
    signs = np.sign(side[np.abs(side) > 0.005])
    assert np.count_nonzero(signs[1:] != signs[:-1]) >= 2


@pytest.mark.slow
def test_push_describe_and_frames():
    kind, sim = pushed()
    d = kind.describe()
    assert d["reached"] is True and d["robots"]["count"] == 4
    st = states(sim)[0]
    assert {"t", "phase", "object", "robots", "obstacles", "distance_to_goal"} <= set(st)
    scene = next(f.data for f in sim.frames if f.topic == "/scene")
    assert "goal" in {e["id"] for e in scene["entities"]}


@pytest.mark.slow
def test_given_places_reposition_and_still_arrive():
    kind, sim = pushed(PUSH, tuple(SIDES_ONLY))
    assert kind.problem is None  # places given: nothing to optimise
    s = sim.summary
    assert s["repositions"] >= 1 and s["reached"]
    phases = [st["phase"] for st in states(sim)]
    assert phases[0] == "reposition" and "push" in phases and phases[-1] == "at_goal"
    assert max(s["max_penetration"].values()) < 2e-3


@pytest.mark.slow
def test_push_is_deterministic():
    kind, sim = pushed()
    again = PushKind(kind.config).simulate({"robots": kind.describe()["robots"]}, 0, 0.0)
    assert [f.data for f in again.frames] == [f.data for f in sim.frames]


@pytest.mark.slow
def test_capture_then_push():
    _, sim = pushed(BOTH)
    s = sim.summary
    assert s["captured"] and s["reached"]
    assert s["capture_time"] < s["total_time"]
    phases = [st["phase"] for st in states(sim, "/capture_and_push/state")]
    assert phases[0] == "approach" and "push" in phases and phases[-1] == "at_goal"
    assert max(s["max_penetration"].values()) < 2e-3


@pytest.mark.slow
def test_push_turns_the_object_to_the_goal_heading():
    kind, sim = pushed(PUSH, ("goal.heading=-0.8",))
    summary = sim.summary
    assert summary["reached"], summary["final_distance"]
    assert summary["final_distance"] <= kind.config.goal.tolerance
    # translate first, then turn in place: within the tolerance when the goal is declared
    at_goal = next(e["t"] for e in summary["events"] if e["event"].startswith("at the goal"))
    rec = next(r for r in states(sim) if r["t"] >= at_goal)
    assert abs(-0.8 - rec["object"]["pose"][2]) <= kind.config.goal.heading_tol + 1e-6
    assert abs(summary["heading_error"]) < 2 * kind.config.goal.heading_tol  # settles there
