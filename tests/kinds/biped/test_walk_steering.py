"""The walk's steering (`sim.kinds.biped.walk.steering`): each step re-anchored to the stance
foot as measured and aimed at its planned foothold; the footstep midpoints' distance to the
path; the learned gait asked only inside its dataset's range."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim.core.scenario import load_scenario
from sim.kinds.biped import learned
from sim.kinds.biped.exudyn_model import PlannedController, make_walk_plan
from sim.kinds.biped.model import build_model
from sim.kinds.biped.problem import BipedProblem
from sim.kinds.biped.walk import footsteps as fs
from sim.kinds.biped.walk.config import FootstepConfig
from sim.kinds.biped.walk.problem import step_config
from sim.kinds.biped.walk.steering import MAX_LENGTH_CHANGE, Steering, foot_poses, solve_step

ROOT = Path(__file__).resolve().parents[3]
ROUGH = ROOT / "scenarios" / "biped_rough.yaml"
DT = 0.01
FOOTSTEPS = FootstepConfig(max_turn=0.3)


@pytest.fixture(scope="module")
def walk4():
    """The four steps of `_walk`, built once (the plans are made per test: steering edits
    them)."""
    return _walk()


def _walk(n: int = 4, turns=(0.0, 0.1, -0.1, 0.0)):
    """n flat steps (lengths 0.16..0.19, the given world turns) from the origin, heading 0.3,
    as the footstep planner lays them, with the learned gait of each (in its box)."""
    cfg = load_scenario(ROUGH)
    d = 0.5 * cfg.robot.hip_width
    stance, steps = (0.0, 0.0, 0.0, 0.3), []
    for k in range(n):
        side = "left" if k % 2 == 0 else "right"
        L = 0.16 + 0.01 * k
        land = fs.landing_of(stance, side, L, turns[k], d, 0.0)
        steps.append(fs.Step(k, side, stance, land, L, turns[k], 0.0, "flat"))
        stance = land
    configs = [step_config(cfg, s, n, steps[i - 1] if i else None) for i, s in enumerate(steps)]
    model = learned.shipped("svr")
    # inside the box IPOPT searches, as the walk's refined gaits are
    boxes = [BipedProblem(c) for c in configs]
    Ps = [
        np.clip(P, b.xl, b.xu)
        for P, b in zip(model.gait(np.array([s.descriptors for s in steps])), boxes, strict=True)
    ]
    return cfg, steps, configs, Ps, model


def _plan(configs, Ps, steps):
    s0 = steps[0].stance
    return make_walk_plan(configs, Ps, DT, np.array(s0[:3]), s0[3])


def _obs(plan, i: int, shift=(0.0, 0.0), turn: float = 0.0, about=None) -> dict:
    """The robot in the plan's pose at the end of control step i - 1 (where a step change at
    i starts from: the plan blends the joints from there, its pelvis rows are the next
    step's), moved rigidly: turned by `turn` about the point `about` (x, y) and shifted."""
    i = i - 1
    p = np.array(plan.pelvis[i], float)
    o = np.zeros(2) if about is None else np.asarray(about, float)
    c, s = math.cos(turn), math.sin(turn)
    rel = p[:2] - o
    p[:2] = o + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]]) + shift
    return {
        "base": {"position": p.tolist(), "yaw_pitch_roll": [plan.pelvis_yaw[i] + turn, 0.0, 0.0]},
        "joints": {"q": plan.q[i].tolist()},
    }


def _steering(plan, configs, Ps, steps, model, gain=0.0):
    return Steering(
        plan,
        configs,
        Ps,
        steps,
        model,
        PlannedController(plan),
        FOOTSTEPS,
        DT,
        bias_gain=gain,
    )


def test_the_step_solved_lands_on_a_foothold_it_can_reach():
    stance = np.array([0.3, -0.2, 0.0, 0.4])
    for side in ("left", "right"):
        target = np.array(fs.landing_of(tuple(stance), side, 0.18, -0.12, 0.08, 0.0))
        L, turn = solve_step(stance, side, target, 0.08, (0.16, -0.1), (0.08, 0.26), 0.3)
        assert pytest.approx(0.18, abs=1e-5) == L and turn == pytest.approx(-0.12, abs=1e-5)
    # limits hold: a foothold 0.2 m further than planned is reached only MAX_LENGTH_CHANGE on
    target = np.array(fs.landing_of(tuple(stance), "left", 0.36, 0.0, 0.08, 0.0))
    L, turn = solve_step(stance, "left", target, 0.08, (0.16, 0.0), (0.08, 0.26), 0.3, False)
    assert pytest.approx(0.16 + MAX_LENGTH_CHANGE) == L and turn == 0.0


def test_the_measured_feet_are_the_plans_footholds(walk4):
    _, steps, configs, Ps, _ = walk4
    plan = _plan(configs, Ps, steps)
    n = round(configs[0].gait.step_time / DT)
    for k in range(1, 4):
        feet = foot_poses(build_model(configs[0]), _obs(plan, k * n))
        side = "left" if k % 2 == 0 else "right"
        np.testing.assert_allclose(feet[side][:3], steps[k].stance[:3], atol=1e-6)
        assert feet[side][3] == pytest.approx(steps[k].stance[3], abs=1e-6)


def test_a_step_where_the_plan_put_it_is_left_as_planned(walk4):
    _, steps, configs, Ps, model = walk4
    plan = _plan(configs, Ps, steps)
    before = {f: np.array(getattr(plan, f)) for f in ("q", "qd", "tau", "zmp", "stance_sole")}
    steer = _steering(plan, configs, Ps, steps, model, gain=0.5)
    n = steer.n_per
    for k in (1, 2, 3):
        steer(k * n, k * n * DT, _obs(plan, k * n))
    for f, v in before.items():
        np.testing.assert_allclose(getattr(plan, f), v, atol=2e-5, err_msg=f)
    assert np.abs(steer.bias).max() < 1e-5


def test_a_step_from_a_misplaced_stance_foot_lands_on_the_planned_foothold(walk4):
    """The robot 3 cm short and turned 0.04 rad at the start of step 2: the step is laid from
    where its stance foot is and still lands on the planned foothold (the joint plan alone
    would carry the error on: 3 cm and more)."""
    _, steps, configs, Ps, model = walk4
    plan = _plan(configs, Ps, steps)
    steer = _steering(plan, configs, Ps, steps, model)
    n, k = steer.n_per, 2
    st = steps[k].stance
    back = -0.03 * np.array([math.cos(st[3]), math.sin(st[3])])
    obs = _obs(plan, k * n, shift=back, turn=0.04, about=st[:2])
    steer(k * n, k * n * DT, obs)
    moved = np.array(st[:2]) + back
    # the step's stance sole in the plan is the measured one, its yaw too
    np.testing.assert_allclose(plan.stance_sole[k * n : (k + 1) * n, :2], [moved] * n, atol=1e-6)
    assert plan.stance_yaw[k * n] == pytest.approx(st[3] + 0.04, abs=1e-6)
    land = np.array(plan.footholds[k + 2]["sole"][:2])
    assert np.linalg.norm(land - np.array(steps[k].landing[:2])) < 0.005
    log = steer.log[-1]
    assert log["length"] > steps[k].length + 0.02  # a longer step makes up for the 3 cm
    assert log["stance_error"] == pytest.approx(0.03, abs=1e-6)


def test_the_landings_bias_is_learned_from_each_miss(walk4):
    _, steps, configs, Ps, model = walk4
    plan = _plan(configs, Ps, steps)
    steer = _steering(plan, configs, Ps, steps, model, gain=0.5)
    n, k = steer.n_per, 1
    st = steps[k].stance
    short = -0.02 * np.array([math.cos(st[3]), math.sin(st[3])])
    steer(k * n, k * n * DT, _obs(plan, k * n, shift=short))
    # 2 cm short of where the step was sent: half of it learned (forward), nothing sideways
    np.testing.assert_allclose(steer.bias, [-0.01, 0.0, 0.0], atol=1e-6)


def test_midpoints_between_footholds_against_the_path_by_hand():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    feet = np.array([[0.1, 0.1], [0.3, -0.1], [0.5, 0.1], [0.7, -0.02]])
    out = fs.path_deviation(path, feet, "m")
    # midpoints (0.2, 0), (0.4, 0), (0.6, 0.04)
    assert out["m_deviation_mean"] == pytest.approx(0.04 / 3)
    assert out["m_deviation_max"] == pytest.approx(0.04)
    # the corner: (1.2, 0.5) is 0.2 from the second leg, not from the first's end
    np.testing.assert_allclose(fs.distance_to_path(path, [[1.2, 0.5], [-0.3, 0.4]]), [0.2, 0.5])
    assert fs.path_deviation(path, feet[:1], "m")["m_deviation_mean"] is None


def test_the_learned_gait_is_asked_only_inside_its_datasets_range():
    data = learned.Dataset(
        X=np.array([[0.1, 0, 0, 0.1], [0, 0, -0.3, 0.22], [0, 0.04, 0, 0.2], [0, -0.06, 0, 0.29]]),
        Y=np.zeros((4, len(learned.TARGETS))),
        source="by hand",
    )
    box = learned.dataset_range(data)
    np.testing.assert_allclose(box[0], [[0, 0, -0.3, 0.1], [0.1, 0, 0, 0.22]])
    np.testing.assert_allclose(box[1], [[0, -0.06, 0, 0.2], [0, 0.04, 0, 0.29]])
    model = learned.shipped("svr")
    asked = np.array([[0.0, 0.0, 0.0, 0.27], [0.0, 0.04, 0.0, 0.27], [0.3, 0.0, 0.5, 0.05]])
    np.testing.assert_allclose(
        model.clamp(asked), [[0, 0, 0, 0.22], [0, 0.04, 0, 0.27], [0.15, 0, 0.3, 0.1]]
    )


def test_the_turn_limit_falls_with_the_length_by_hand():
    cfg = load_scenario(ROUGH, ["footsteps.long_turn=0.1", "footsteps.max_turn=0.2"])
    f = cfg.footsteps
    assert fs.turn_limit(f, 0.16, 0.16) == pytest.approx(0.2)
    assert fs.turn_limit(f, 0.21, 0.16) == pytest.approx(0.1)  # 0.05 m over: half
    assert fs.turn_limit(f, 0.16, 0.24) == pytest.approx(0.04)  # after a long step too
    assert fs.turn_limit(f, 0.12, 0.27) == 0.0
    off = load_scenario(ROUGH, ["footsteps.max_turn=0.2"]).footsteps
    assert fs.turn_limit(off, 0.27, 0.27) == pytest.approx(0.2)


@pytest.mark.parametrize("scenario", ["biped_rough", "biped_ditch", "biped_ditch_moved"])
def test_footstep_midpoints_follow_the_path(scenario):
    """The nearest-path choice keeps the point between the feet within 5 cm of the path on
    average (the aim rule, the lecture's, cuts the bends: 0.17 m on biped_rough as it was)."""
    from sim.kinds.biped.walk import terrain as walk_terrain

    def deviation(*sets):
        cfg = load_scenario(ROOT / "scenarios" / f"{scenario}.yaml", list(sets))
        g = walk_terrain.build(cfg)
        path = fs.descend(fs.arrival_time(g, cfg), g, cfg.start, cfg.goal, 0.1)
        plan = fs.plan_footsteps(g, cfg, path)
        feet = np.array([plan.start_pose] + [s.landing for s in plan.steps])[:, :2]
        for s in plan.steps:
            assert abs(s.turn) <= fs.turn_limit(cfg.footsteps, s.length, s.length) + 1e-9
        return fs.path_deviation(path, feet, "m")["m_deviation_mean"], cfg

    near, cfg = deviation()
    assert cfg.footsteps.choose == "path"
    assert near <= 0.05
    if scenario == "biped_rough":  # as it was planned before
        aimed, _ = deviation("footsteps.choose=aim", "footsteps.max_turn=0.15")
        assert aimed > 0.1


def test_a_saved_model_keeps_its_datasets_range(tmp_path):
    model = learned.shipped("svr")
    model.save(tmp_path / "m.skops")
    back = learned.load(tmp_path / "m.skops")
    np.testing.assert_array_equal(back.span, model.span)
    asked = np.array([[0.0, 0.0, 0.0, 0.27]])
    np.testing.assert_allclose(back.clamp(asked), [[0, 0, 0, 0.22]])
    # a file saved without a range (before it was kept): nothing is clamped
    bare = learned.GaitModel(model.name, model.estimator, model.source)
    bare.save(tmp_path / "bare.skops")
    old = learned.load(tmp_path / "bare.skops")
    assert old.span is None
    np.testing.assert_array_equal(old.clamp(asked), asked)
