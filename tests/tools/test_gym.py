"""tools/gym.py: every lock-step kind is a Gymnasium environment, built from the registry.

Gymnasium's own checker on every registered env; the kind's own controller driven through
`step()` gives the built-in simulation's summary (as lock-step over Zenoh does); the rewards
add up to the hand-computed progress; closing mid-episode ends the simulation's thread;
`make_vec(..., "async")` steps two envs in two processes."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env

from sim.core import registry
from tools import gym as cosim_gym

#: the kinds that have a controller section and so a lock-step spec (the issue's list)
LOCKSTEP_KINDS = {"swarm_capture", "push", "capture_and_push", "rover", "biped"}


def make(kind: str, *more: str, **kwargs):
    """The kind's env at its quick (smoke) settings."""
    overrides = [*registry.spec(kind).smoke, *more]
    return gymnasium.make(
        cosim_gym.env_id(kind), overrides=overrides, disable_env_checker=True, **kwargs
    )


def episode_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name == "cosim-gym-episode" and t.is_alive()]


def test_every_kind_with_a_lockstep_spec_is_registered_and_no_other():
    ids = set(cosim_gym.ENV_IDS)
    assert {f"cosim/{k}-v0" for k in LOCKSTEP_KINDS} <= ids
    assert "cosim/grasp-v0" not in ids  # a grasp has no controller to hand over
    for env_id in ids:
        assert env_id in gymnasium.registry
        assert gymnasium.spec(env_id).entry_point == "tools.gym:CosimEnv"


def test_space_of_a_schema_bounds_enums_open_keys_and_columns():
    schema = {
        "type": "object",
        "required": ["a", "mode", "robots", "wheels"],
        "properties": {
            "a": {"type": "number", "minimum": -2, "maximum": 3},
            "free": {"type": "number"},  # optional, in both samples: in the space
            "once": {"type": "number"},  # optional, in one sample only: left out
            "name": {"type": "string"},
            "mode": {"enum": ["go", "stop"]},
            "count": {"type": "integer", "minimum": 0},
            "robots": {"type": "object", "additionalProperties": {"type": "array"}},
            "wheels": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {"w": {"type": "number"}, "xy": {"type": "array"}},
                },
            },
        },
    }
    schema["properties"]["robots"]["additionalProperties"]["items"] = {"type": "number"}
    schema["properties"]["wheels"]["items"]["properties"]["xy"]["items"] = {"type": "number"}
    wheels = [{"w": 1.0, "xy": [0.0, 1.0]}, {"w": 2.0, "xy": [2.0, 3.0]}, {"w": 3.0, "xy": [4, 5]}]
    first = {
        "a": 0.5,
        "free": 1.0,
        "once": 2.0,
        "name": "x",
        "mode": "stop",
        "count": 4,
        "robots": {"r0": [1.0, 2.0], "r1": [3.0, 4.0]},
        "wheels": wheels,
    }
    second = {k: v for k, v in first.items() if k != "once"}
    field = cosim_gym.space_of(schema, [first, second])
    space = field.space
    assert set(space.keys()) == {"a", "free", "mode", "count", "robots", "wheels"}
    assert space["a"].low == -2 and space["a"].high == 3
    assert space["free"].low == -math.inf and space["free"].high == math.inf
    assert space["count"].dtype == np.int64 and space["count"].low == 0
    assert space["mode"] == spaces.Discrete(2)
    assert set(space["robots"].keys()) == {"r0", "r1"}
    assert space["robots"]["r1"].shape == (2,)
    assert space["wheels"]["w"].shape == (3,) and space["wheels"]["xy"].shape == (3, 2)
    value = field.encode(second)
    assert space.contains(value)
    assert value["mode"] == 1
    assert value["wheels"]["xy"].tolist() == [[0, 1], [2, 3], [4, 5]]
    back = field.decode(value)
    assert back == {k: v for k, v in second.items() if k != "name"}
    assert json.dumps(back)  # plain JSON again


@pytest.mark.slow
@pytest.mark.parametrize("env_id", cosim_gym.ENV_IDS)
def test_gymnasiums_checker_passes(env_id):
    kind = gymnasium.spec(env_id).kwargs["kind"]
    env = make(kind)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # unbounded Boxes are warned about, by design
            check_env(env.unwrapped)
    finally:
        env.close()
    assert not episode_threads()


def drive(env, policy, through_space: bool):
    """One episode with `policy(step, t, obs)` on the JSON observation in info; its actions
    handed to step() as JSON or as values of the action space."""
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    rewards, step = [], 0
    while True:
        action = policy(step, info["obs"]["t"], info["obs"])
        if through_space:
            action = env.unwrapped._act_field.encode(action)
            assert env.action_space.contains(action)
        obs, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        step += 1
        if terminated or truncated:
            return rewards, terminated, truncated, info
        assert env.observation_space.contains(obs)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "through_space"), [("rover", True), ("swarm_capture", False)])
def test_the_kinds_own_controller_through_gym_gives_the_built_in_summary(kind, through_space):
    env = make(kind)
    try:
        unwrapped = env.unwrapped
        _rewards, terminated, truncated, info = drive(
            env, unwrapped.kind.agent_policy(), through_space
        )
    finally:
        env.close()
    # the built-in run of the same solution: the kind's own controller inside the simulation
    built_in = registry.kind_class(kind)(unwrapped.config).simulate(unwrapped.solution, 0, 0.0)
    assert json.dumps(info["summary"], sort_keys=True) == json.dumps(
        built_in.summary, sort_keys=True
    )
    assert terminated != truncated
    assert terminated == bool(built_in.summary.get("passed"))


@pytest.mark.slow
def test_rover_rewards_add_up_to_the_progress_towards_the_goal():
    env = make("rover")
    try:
        obs, info = env.reset(seed=0)
        goal = np.asarray(env.unwrapped.config.goal, float)
        d0 = float(np.linalg.norm(obs["pose"]["position"][:2] - goal))
        policy = env.unwrapped.kind.agent_policy()
        rewards, terminated, truncated, info = drive(env, policy, False)
    finally:
        env.close()
    last = np.asarray(info["obs"]["pose"]["position"][:2])
    assert truncated and not terminated  # 4 s of driving: the time budget ends it
    assert info["summary"]["ended"] == "time budget used up"
    assert rewards[-1] == 0.0  # no bonus, no penalty
    progress = d0 - float(np.linalg.norm(last - goal))
    assert progress > 0.5  # the follower drives towards the goal
    assert sum(rewards) == pytest.approx(progress, abs=1e-9)


def test_reset_and_close_mid_episode_end_the_simulation_thread():
    env = make("swarm_capture")
    try:
        first, _ = env.reset(seed=0)
        for _ in range(3):
            env.step(env.action_space.sample())
        assert len(episode_threads()) == 1
        again, _ = env.reset(seed=0)  # the running episode is aborted, a new one starts
        assert len(episode_threads()) == 1
        assert json.dumps(_plain(first)) == json.dumps(_plain(again))
        env.step(env.action_space.sample())
    finally:
        env.close()
    assert not episode_threads()
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(env.action_space.sample())


def test_a_bad_action_names_the_field():
    env = make("swarm_capture")
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"bad action: wheels/r0/1: 'x' is not of type"):
            env.step({"wheels": {"r0": [1.0, "x"]}})
        with pytest.raises(ValueError, match="'wheels' is a required property"):
            env.step({"wheelz": {}})
        good = env.action_space.sample()
        with pytest.raises(ValueError, match="avoidances: -1 is less than the minimum of 0"):
            env.step(good | {"avoidances": np.int64(-1)})
        with pytest.raises(ValueError, match="not a finite number"):
            env.step(good | {"wheels": good["wheels"] | {"r1": np.array([0.0, np.nan])}})
        with pytest.raises(ValueError, match="is not of type 'integer'"):
            env.step(good | {"avoidances": True})
        env.step(good)  # the episode goes on
    finally:
        env.close()


def test_a_bad_override_is_a_clear_error():
    with pytest.raises(ValueError, match=r"robots\.max: planar form closure needs at least 4"):
        make("swarm_capture", "robots.min=3", "robots.max=3")


def test_the_module_colon_id_form_and_a_given_solution():
    env = make("swarm_capture")
    solution = env.unwrapped.solution
    env.close()
    other = gymnasium.make(
        "tools.gym:cosim/swarm_capture-v0",
        overrides=list(registry.spec("swarm_capture").smoke),
        solution=solution,
        disable_env_checker=True,
        sim__duration=7.5,  # a keyword override, `sim.duration=7.5`
    )
    try:
        assert other.unwrapped.config.sim.duration == 7.5
        assert other.unwrapped.solution == solution
        obs, _info = other.reset(seed=0)
        assert other.observation_space.contains(obs)
    finally:
        other.close()


@pytest.mark.slow
def test_make_vec_async_steps_two_envs_in_two_processes():
    vec = gymnasium.make_vec(
        "cosim/swarm_capture-v0",
        num_envs=2,
        vectorization_mode="async",
        overrides=list(registry.spec("swarm_capture").smoke),
    )
    try:
        obs, _ = vec.reset(seed=0)
        assert obs["t"].shape == (2,)
        vec.action_space.seed(0)
        for _ in range(5):
            obs, reward, _terminated, _truncated, _info = vec.step(vec.action_space.sample())
        assert reward.shape == (2,)
        assert np.all(obs["t"] > 0)
        # the same scenario and seed: both envs are at the same state for the same actions
        assert obs["robots"]["r0"]["pose"].shape == (2, 3)
    finally:
        vec.close()


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return np.asarray(value).tolist()


def _gap_sum(obs: dict, vertices, radius: float) -> float:
    """Robots' gaps to the object outline, from shapely (an independent distance)."""
    from shapely.geometry import Point, Polygon

    x, y, th = obs["object"]["pose"]
    c, s = math.cos(th), math.sin(th)
    outline = Polygon([(x + c * vx - s * vy, y + s * vx + c * vy) for vx, vy in vertices])
    gaps = [outline.distance(Point(r["pose"][:2])) - radius for r in obs["robots"].values()]
    return sum(max(g, 0.0) for g in gaps)


@pytest.mark.slow
def test_swarm_capture_rewards_add_up_to_the_gaps_closed_and_the_bonus():
    env = make("swarm_capture")
    try:
        _, info = env.reset(seed=0)
        first = info["obs"]
        cfg = env.unwrapped.config
        rewards, terminated, truncated, info = drive(env, env.unwrapped.kind.agent_policy(), False)
    finally:
        env.close()
    assert info["summary"]["captured"] and terminated and not truncated
    v, r = cfg.object.vertices, cfg.robots.radius
    closed = _gap_sum(first, v, r) - _gap_sum(info["obs"], v, r)
    assert closed > 0.5
    assert rewards[-1] == 1.0  # the bonus of a mission that passed
    assert sum(rewards) == pytest.approx(closed + 1.0, abs=1e-6)


@pytest.mark.slow
def test_a_biped_walk_of_all_its_steps_is_truncated_and_pays_for_its_work():
    env = make("biped")
    try:
        obs, _ = env.reset(seed=0)
        start = obs["base"]["position"][:2].copy()
        rewards, terminated, truncated, info = drive(env, env.unwrapped.kind.agent_policy(), False)
    finally:
        env.close()
    assert not info["summary"]["fell"]
    assert truncated and not terminated
    walked = float(np.linalg.norm(np.asarray(info["obs"]["base"]["position"][:2]) - start))
    assert walked > 0.05
    assert sum(rewards[:-1]) == pytest.approx(walked, abs=1e-9)
    assert rewards[-1] < 0  # the work's cost, at the end


@pytest.mark.slow
def test_record_writes_each_episode_as_a_run_folder(tmp_path):
    from mcap.reader import make_reader
    from rerun.chunk import RrdReader

    env = make("swarm_capture", record=tmp_path)
    try:
        rewards, terminated, truncated, info = drive(env, env.unwrapped.kind.agent_policy(), False)
    finally:
        env.close()
    other = make("swarm_capture", record=tmp_path, record_rerun=False)
    try:
        other.reset(seed=0)  # an episode cut short by close()
        other.step(other.action_space.sample())
    finally:
        other.close()
    run = tmp_path / info["run_dir"].rsplit("/", 1)[-1]
    assert sorted(p.name.endswith(".partial") for p in tmp_path.iterdir()) == [False, True]
    result = json.loads((run / "result.json").read_text())
    assert result["status"] == "ok" and result["kind"] == "swarm_capture"
    assert result["solutions"][0]["verification"] == info["summary"] | {"t_start": 0.0}
    assert result["episode"] == {
        "steps": len(rewards),
        "return": pytest.approx(sum(rewards)),
        "terminated": terminated,
        "truncated": truncated,
    }
    assert result["verdict"]["passed"] is True
    with (run / "recording.mcap").open("rb") as f:
        topics = [channel.topic for _, channel, _ in make_reader(f).iter_messages()]
    assert topics.count("/swarm_capture/state") == len(rewards)  # one per control step
    assert "/views" in topics
    entities = {c.entity_path for c in RrdReader(run / "recording.rrd").stream()}
    assert any("swarm_capture" in e for e in entities)
    partial = next(p for p in tmp_path.iterdir() if p.name.endswith(".partial"))
    assert json.loads((partial / "result.json").read_text())["status"] == "interrupted"
    assert (partial / "recording.mcap").is_file() and not (partial / "recording.rrd").exists()


CTRL_C_SCRIPT = """
import sys, threading
import gymnasium
import tools.gym
from sim.core import registry

env = gymnasium.make("cosim/swarm_capture-v0", disable_env_checker=True,
                     overrides=[*registry.spec("swarm_capture").smoke, "sim.duration=600",
                                "sim.stop_when_done=false"])
env.reset(seed=0)
action = env.action_space.sample()
close = sys.argv[1] == "close"
last = None
try:
    n = 0
    while True:
        obs, *_ = env.step(action)  # nearly all the time is spent in here
        last = float(obs["t"])
        n += 1
        if n == 20:
            print("stepping", flush=True)
except KeyboardInterrupt:
    if close:
        try:
            obs, *_ = env.step(action)
            # Ctrl-C between two steps: the episode goes on, one control step further
            print("went on", round(float(obs["t"]) - last, 9), flush=True)
        except RuntimeError as exc:  # Ctrl-C in a step: that episode takes no more actions
            print("refused", "reset" in str(exc), flush=True)
        env.close()
        alive = [t for t in threading.enumerate() if t.name == "cosim-gym-episode"]
        print("closed", len(alive), flush=True)
    raise
"""


@pytest.mark.slow
@pytest.mark.parametrize("close", ["close", "forget"])
def test_ctrl_c_mid_episode_ends_the_process_and_its_simulation(close):
    """Ctrl-C while step() waits for the simulation: KeyboardInterrupt in the main thread;
    close() then ends the simulation's thread, and a forgotten env does not hold up exit."""
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen(
        [sys.executable, "-c", CTRL_C_SCRIPT, close],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout.readline().strip() == "stepping"
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode != 0 and "KeyboardInterrupt" in err
    if close == "close":
        words = out.split()
        assert words[-2:] == ["closed", "0"]
        assert words[:2] in (["refused", "True"], ["went", "on"])
        if words[0] == "went":  # one control step of the swarm (20 Hz) further, no more
            assert float(words[2]) == pytest.approx(0.05)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",  # in the xdist group of the scenario's shared tiny run (tests/conftest.py)
    [pytest.param(n, marks=pytest.mark.xdist_group(n)) for n in ("swarm_capture", "rover_hills")],
)
def test_first_solution_is_what_a_run_simulates_first(name, tiny_run):
    """`tools.runner.first_solution` (the episodes' default) against a real run's result."""
    from sim.core.scenario import load_scenario
    from tests.conftest import ROOT, tiny_overrides
    from tools.runner import first_solution

    path = ROOT / "scenarios" / f"{name}.yaml"
    result = tiny_run(path).result
    simulated = [s for s in result["solutions"] if s.get("verification")]
    first = min(simulated, key=lambda s: s["verification"]["t_start"])
    config = load_scenario(path, tiny_overrides(path))
    mine = first_solution(config, registry.kind_class(config.kind)(config))
    assert json.dumps(mine, sort_keys=True) == json.dumps(
        {k: v for k, v in first.items() if k != "verification"}, sort_keys=True
    )
