"""A plug-in kind with a lock-step spec (`tests/fixtures/toy_lockstep`, pip-installed into a
temporary folder, no reward of its own) is a Gymnasium environment with no code of its own:
registered on import, checked by Gymnasium's checker, its own controller through the API
gives its built-in summary, and the contract's default reward scores 0 and terminates."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOY = ROOT / "tests" / "fixtures" / "toy_lockstep"
PIP_INSTALL = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps"]
PIP_INSTALL += ["--no-build-isolation", "--no-index"]

SCRIPT = """
import json, warnings
import gymnasium
from gymnasium.utils.env_checker import check_env
import tools.gym
from sim.core import registry

out = {"ids": tools.gym.ENV_IDS}
env = gymnasium.make("cosim/toy_lockstep-v0", disable_env_checker=True)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    check_env(env.unwrapped)
out["action_space"] = str(env.action_space)
policy = env.unwrapped.kind.agent_policy()
obs, info = env.reset(seed=0)
rewards, n = [], 0
while True:
    obs, reward, terminated, truncated, info = env.step(policy(n, info["obs"]["t"], info["obs"]))
    rewards.append(reward)
    n += 1
    if terminated or truncated:
        break
env.close()
u = env.unwrapped
built_in = registry.kind_class("toy_lockstep")(u.config).simulate(u.solution, 0, 0.0)
out |= {"summary": info["summary"], "built_in": built_in.summary, "rewards": rewards,
        "terminated": terminated, "truncated": truncated}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_a_plugin_kind_with_a_lockstep_spec_is_an_environment(tmp_path):
    site = tmp_path / "site"
    done = subprocess.run(
        [*PIP_INSTALL, "--target", str(site), str(TOY)], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]))
    run = subprocess.run(
        [sys.executable, "-c", SCRIPT], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert "cosim/toy_lockstep-v0" in out["ids"]
    assert "Box(-20.0, 20.0" in out["action_space"]  # the schema's bounds
    assert out["summary"] == out["built_in"]
    assert out["summary"]["steps"] == len(out["rewards"])  # one step() a control step
    assert out["summary"]["passed"]  # the PD law brings the mass home
    assert set(out["rewards"]) == {0.0}  # the contract's default reward
    assert out["terminated"] and not out["truncated"]
