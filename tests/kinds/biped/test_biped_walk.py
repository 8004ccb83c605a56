"""The optimised step walked in Exudyn: it does not fall, the physics is real (momentum
balance, no sinking, no flying off), the controller is the one that drives it, and the
records are plain JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped.exudyn_model import make_ground, make_plan, walk
from sim.kinds.biped.figures import gait_data, gait_figure
from sim.kinds.biped.problem import BipedProblem
from tools.biped_optimise import optimise_step

pytestmark = pytest.mark.xdist_group("test_biped_walk")  # one worker: module fixtures once

TINY = ["seed=2", "ga.population=24", "ga.generations=15", "refine.max_iter=60"]


@pytest.fixture(scope="module")
def config():

    return parse_scenario("name: t\nkind: biped\n", overrides=[*TINY, "verify.steps=2"])


@pytest.fixture(scope="module")
def gait_P(config):
    return optimise_step(config).P


@pytest.fixture(scope="module")
def walked(config, gait_P):
    return walk(config, gait_P)


@pytest.mark.slow
def test_walk_does_not_fall_and_goes_where_planned(walked) -> None:
    s = walked.summary
    assert s["solver_ok"] and not s["fell"]
    assert s["sim_time"] == pytest.approx(2 * 0.6, abs=0.01)
    assert s["distance"] == pytest.approx(s["planned_distance"], rel=0.2)
    assert s["pelvis_error_max"] < 0.1


@pytest.mark.slow
def test_walk_physics_is_real(walked, config) -> None:
    s = walked.summary
    # the ground carries the robot: vertical contact impulse = weight x time + momentum change
    assert abs(s["vertical_impulse_error"]) < 0.03
    assert s["mean_normal_force_per_weight"] == pytest.approx(1.0, abs=0.05)
    # feet neither sink nor does the pelvis fly off
    assert s["max_penetration"] < 5e-3
    z = np.array([r["base"]["position"][2] for r in walked.records])
    assert np.all(np.abs(z - z[0]) < 0.05)
    q = np.array([r["base"]["quaternion"] for r in walked.records])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)


def test_centre_of_pressure_follows_the_planned_zmp(walked) -> None:
    s = walked.summary
    assert s["cop_vs_zmp_in_foot_mean"] < 0.06
    assert s["joint_error_max"] < 0.1


def test_records_are_plain_json_with_what_drawing_needs(walked) -> None:
    rec = walked.records[10]
    json.dumps(walked.records, allow_nan=False)
    json.dumps(walked.summary, allow_nan=False)
    for key in (
        "t",
        "base",
        "q",
        "torque",
        "planned_torque",
        "links",
        "soles",
        "com",
        "cop",
        "zmp_planned",
        "contact_force",
        "feet",
    ):
        assert key in rec
    assert len(rec["q"]) == 14 and len(rec["soles"]["left"]) == 4
    assert set(rec["base"]) >= {"position", "quaternion"}


@pytest.mark.slow
def test_the_controller_drives_the_walk(config, gait_P) -> None:
    """A controller that holds the first pose instead of the plan goes nowhere: the walk
    really uses what the controller returns, once per control step, with plain-JSON obs."""
    plan = make_plan(config, gait_P, config.verify.steps, config.verify.control_dt)
    seen = []

    def hold(step, t, obs):
        seen.append(step)
        json.dumps(obs, allow_nan=False)
        assert set(obs) >= {"joints", "contacts", "base"}
        return {"joint_targets": plan.q[0].tolist()}

    held = walk(config, gait_P, controller=hold)
    assert seen[:3] == [0, 1, 2]
    moved = np.linalg.norm(
        np.subtract(
            held.records[-1]["base"]["position"][:2], held.records[0]["base"]["position"][:2]
        )
    )
    assert moved < 0.5 * held.summary["planned_distance"]


def test_a_bad_action_is_refused(config, gait_P) -> None:
    with pytest.raises(ValueError, match="joint_targets"):
        walk(config, gait_P, controller=lambda k, t, obs: {"joint_targets": [0.0] * 3})


def test_stairs_ground_has_treads_and_risers() -> None:
    cfg = parse_scenario(
        "name: t\nkind: biped\nterrain: {type: stairs, height: 0.04}\ngait: {step_length: 0.25}\n"
    )
    g = make_ground(cfg, 3)
    off = 0.03
    assert g.height(np.array([0.0, 0.25 + off, -0.25 + off])) == pytest.approx([0, 0.04, -0.04])
    assert len(g.triangles) > 10


@pytest.mark.slow
def test_gait_png_is_written(tmp_path, config, gait_P) -> None:
    out = gait_figure(tmp_path / "gait.png", gait_data(BipedProblem(config), gait_P))
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_exudyn_tree_is_the_optimisers_model(config, gait_P) -> None:
    """One description: Exudyn's mass matrix and right-hand side (gravity, Coriolis) of the
    KinematicTree equal the Newton-Euler of the optimiser's model at a random state."""
    import exudyn as exu

    from sim.kinds.biped import dynamics as dy
    from sim.kinds.biped import spatial as sp
    from sim.kinds.biped.exudyn_model import build_world, mass_matrix
    from sim.kinds.biped.model import build_model

    model = build_model(config)
    plan = make_plan(config, gait_P, 1, config.verify.control_dt)
    world = build_world(config, model, plan, 1)
    mbs = world.mbs
    for name in ("jointPControlVector", "jointDControlVector", "jointForceVector"):
        mbs.SetObjectParameter(world.tree, name, [0.0] * 20)
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-0.3, 0.3, 14), rng.uniform(-1, 1, 14)
    q[3] = q[9] = 0.6
    u = np.concatenate([[0.1, 0.2, 2.0, 0, 0, 0], world.signs * q])  # clear of the ground
    ud = np.concatenate([[0.3, -0.2, 0.1, 0, 0, 0], world.signs * qd])
    solver = exu.MainSolverStatic()
    solver.InitializeSolver(mbs, exu.SimulationSettings())
    mbs.systemData.SetODE2Coordinates(u.tolist(), exu.ConfigurationType.Current)
    mbs.systemData.SetODE2Coordinates_t(ud.tolist(), exu.ConfigurationType.Current)
    solver.ComputeMassMatrix(mbs)
    solver.ComputeODE2RHS(mbs)
    M = np.array(solver.GetSystemMassMatrix())[:20, :20]
    rhs = np.array(solver.GetSystemResidual())[:20]
    # Exudyn's base: x, y, z, then rotations about z, y, x; right-leg roll/yaw mirrored
    perm = [0, 1, 2, 5, 4, 3, *range(6, 20)]
    S = np.concatenate([np.ones(6), world.signs])
    mine = mass_matrix(model, q)[np.ix_(perm, perm)] * np.outer(S, S)
    np.testing.assert_allclose(M, mine, atol=1e-10)
    dyn = dy.rnea(sp.NP, model, sp.I3, sp.ZERO, sp.ZERO, sp.ZERO, list(q), list(qd), [0.0] * 14)
    bias = np.concatenate([dyn.f0, dyn.n0, dyn.tau])[perm] * S
    np.testing.assert_allclose(rhs, -bias, atol=1e-10)
