"""Where two separately optimised steps meet (`make_walk_plan`): angles and rates continue
without a jump, the feed-forward torques are each step's own (as in steady walking: the
double-support load moves to the other foot there); and each step's rear foot is where the
last step put it (`gait.rear_length`, `gait.rear_turn`), not one step length behind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped import gait
from sim.kinds.biped.exudyn_model import make_walk_plan
from sim.kinds.biped.walk.footsteps import Step
from sim.kinds.biped.walk.problem import step_config


def _config(*sets: str):
    return parse_scenario("name: t\nkind: biped\n", overrides=list(sets))


def _two_steps():
    a = _config("gait.step_length=0.16", "gait.turn=0.0")
    b = _config("gait.step_length=0.24", "gait.turn=0.1", "gait.rear_length=0.16")
    Ps = []
    for i, c in enumerate((a, b)):
        lo, hi = gait.bounds(gait.make_setup(c), c)
        Ps.append(lo + (0.35 + 0.3 * i) * (hi - lo))  # two different gaits inside the bounds
    return [a, b], Ps


def test_angles_and_rates_continue_across_the_step_change():
    """At the boundary each signal changes by no more than a few control steps' worth of its
    own rate (a jump of the second plan's start would be many times that)."""
    configs, Ps = _two_steps()
    dt = configs[0].verify.control_dt
    plan = make_walk_plan(configs, Ps, dt, np.zeros(3), 0.0)
    n = round(configs[0].gait.step_time / dt)
    for name in ("q", "qd"):
        x = getattr(plan, name)
        typical = np.abs(np.diff(x[n - 6 : n], axis=0)).max(axis=0)  # before the change
        step = np.abs(x[n] - x[n - 1])
        assert np.all(step <= 3 * typical + 1e-6), (name, step.max(), typical.max())
    # the angles follow their rates across the change (no angle without its rate)
    mid = 0.5 * (plan.qd[n - 1] + plan.qd[n])
    np.testing.assert_allclose(plan.q[n] - plan.q[n - 1], mid * dt, atol=2e-3)


def test_without_blending_the_second_gait_would_jump():
    """The guard of the test above: the two gaits really differ at the change."""
    configs, Ps = _two_steps()
    T = configs[0].gait.step_time
    end = gait.evaluate_at(gait.make_setup(configs[0]), Ps[0], np.array([T]))
    start = gait.evaluate_at(gait.make_setup(configs[1]), Ps[1], np.array([0.0]))
    assert np.abs(end["qd"][0] - start["qd"][0]).max() > 0.05


def test_identical_steps_make_the_steady_walks_plan():
    """Steps of one gait laid end to end are `make_plan`'s steady walk, torques and all."""
    from sim.kinds.biped.exudyn_model import make_plan

    configs, Ps = _two_steps()
    c, P = configs[0], Ps[0]
    dt = c.verify.control_dt
    steady = make_plan(c, P, 3, dt)
    laid = make_walk_plan([c] * 3, [P] * 3, dt, np.zeros(3), 0.0)
    for name in ("q", "qd", "tau", "zmp", "pelvis", "com"):
        np.testing.assert_allclose(getattr(laid, name), getattr(steady, name), atol=1e-6)


def test_the_rear_foot_is_where_the_last_step_put_it():
    """Straight: the swing foot lifts off rear_length behind, one foot spacing aside; turned:
    the rear foot yawed by -rear_turn at the same distance as a mirrored step of that turn."""
    c = _config("gait.step_length=0.21", "gait.rear_length=0.27")
    s = gait.make_setup(c)
    d = s.d
    np.testing.assert_allclose(s.lift_off.sole, [-0.27, -2 * d, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.landing.sole, [0.21, -2 * d, 0.0], atol=1e-12)
    steady = gait.make_setup(_config("gait.step_length=0.21"))
    np.testing.assert_allclose(steady.lift_off.sole, [-0.21, -2 * d, 0.0], atol=1e-12)
    turned = gait.make_setup(
        _config("gait.step_length=0.2", "gait.turn=0.1", "gait.rear_turn=-0.2")
    )
    yaw = math.atan2(turned.lift_off.rotation[1, 0], turned.lift_off.rotation[0, 0])
    assert yaw == pytest.approx(0.2)
    assert np.hypot(*turned.lift_off.sole[:2]) == pytest.approx(np.hypot(0.2, 2 * turned.d))


def test_the_walk_gives_each_step_the_last_steps_length_and_turn():
    walk = parse_scenario(
        "name: w\nkind: biped_walk\nterrain: {size: [2.0, 2.0]}\nstart: [0.3, 1.0]\n"
        "goal: [1.7, 1.0]\n"
    )
    prev = Step(0, "left", (0, 0, 0, 0), (0.27, -0.1, 0, 0.1), 0.27, 0.1, 0.0, "flat")
    here = Step(1, "right", (0.27, -0.1, 0, 0.1), (0.5, 0, 0, 0.2), 0.21, 0.1, 0.0, "flat")
    c = step_config(walk, here, 2, prev)
    assert c.gait.step_length == pytest.approx(0.21)
    assert c.gait.rear_length == pytest.approx(0.27)
    assert c.gait.rear_turn == pytest.approx(-0.1)  # the right foot's step is mirrored
    assert step_config(walk, prev, 2).gait.rear_length is None


def test_the_rear_foot_is_the_last_stance_foot_in_the_world():
    """Laid end to end as the walk lays them (the next step mirrored, from the landing), the
    rear foot of step k+1 lands exactly on step k's stance sole, turned or not, longer or
    shorter: the geometry closes."""
    rng = np.random.default_rng(5)
    for _ in range(6):
        L0, L1 = rng.uniform(0.1, 0.28, 2)
        t0, t1 = rng.uniform(-0.2, 0.2, 2)
        a = gait.make_setup(_config(f"gait.step_length={L0}", f"gait.turn={t0}"))
        prev = Step(0, "left", (0, 0, 0, 0), (0, 0, 0, 0), L0, t0, 0.0, "flat")
        here = Step(1, "right", (0, 0, 0, 0), (0, 0, 0, 0), L1, -t1, 0.0, "flat")
        walk = parse_scenario(
            "name: w\nkind: biped_walk\nterrain: {size: [2.0, 2.0]}\nstart: [0.3, 1.0]\n"
            "goal: [1.7, 1.0]\n"
        )
        b = gait.make_setup(step_config(walk, here, 2, prev))
        c, s = math.cos(t0), math.sin(t0)
        frame = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, -1.0, 1.0])
        rear = a.landing.sole + frame @ b.lift_off.sole
        yaw = t0 - math.atan2(b.lift_off.rotation[1, 0], b.lift_off.rotation[0, 0])
        np.testing.assert_allclose(rear, 0.0, atol=1e-12)
        assert yaw == pytest.approx(0.0, abs=1e-12)


def test_the_swing_foot_leaves_from_the_rear_foot_and_the_pelvis_from_between_the_feet():
    """With a rear foot 0.27 m behind turned -0.15 rad and a 0.2 m step turning 0.1 rad, the
    swing foot is where it stood when single support starts (no jump at the knot), and the
    pelvis starts half-way between the two feet's yaws."""
    from sim.kinds.biped import spatial as sp

    c = _config(
        "gait.step_length=0.2", "gait.turn=0.1", "gait.rear_length=0.27", "gait.rear_turn=0.15"
    )
    s = gait.make_setup(c)
    lo, hi = gait.bounds(s, c)
    P = [np.float64(v) for v in 0.5 * (lo + hi)]
    _, td1, _, td2, _ = gait.knots(s, P[0])
    foot, rot = gait.swing_foot(sp.NP, s, P, 1, td1)
    np.testing.assert_allclose(np.asarray(foot, float)[:2], s.lift_off.sole[:2], atol=1e-12)
    rot = np.array([[float(x) for x in row] for row in rot])
    np.testing.assert_allclose(rot, s.lift_off.rotation, atol=1e-12)
    land, _ = gait.swing_foot(sp.NP, s, P, 2, td2)
    np.testing.assert_allclose(np.asarray(land, float)[:2], s.landing.sole[:2], atol=1e-12)
    assert float(gait.pelvis(sp.NP, s, P, 0, 0.0).yaw) == pytest.approx(-0.075)
    assert float(gait.pelvis(sp.NP, s, P, 3, s.T).yaw) == pytest.approx(0.05)
