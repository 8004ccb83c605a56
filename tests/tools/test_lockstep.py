"""Lock-step co-simulation of a swarm run with the example external controller, over a real
router on loopback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bridge.zenoh_cosim import AgentClient, LockStepTimeout, lockstep_for
from sim.core.scenario import load_scenario
from sim.kinds.swarm.kind import SwarmCaptureKind
from tests.conftest import router_and_two_sessions
from tools.runner import RunOptions, run_config

pytestmark = pytest.mark.xdist_group("test_lockstep")  # one worker: module fixtures once

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios/swarm_capture.yaml"
TINY = ["ga.population=16", "ga.generations=6", "sim.duration=6"]


def projective_policy(config):
    """The kind's built-in planner as the external agent's policy (`tools.agent` runs it)."""
    return SwarmCaptureKind(config).agent_policy()


@pytest.fixture(scope="module")
def net():
    yield from router_and_two_sessions()


def run(tmp: Path, name: str, overrides: list[str], session=None, run_id="lockstep-test"):
    config = load_scenario(SCENARIO, TINY + overrides)
    options = RunOptions(out=tmp / name, rerun=False, plots=False, run_id=run_id)
    options.controller = lockstep_for(config, session, run_id)
    if options.controller is not None:
        assert options.controller.wait_for_agent()
    try:
        return run_config(config, options).result
    finally:
        if options.controller is not None:
            options.controller.close()


def comparable(result: dict) -> str:
    return json.dumps({k: v for k, v in result.items() if k != "timing"}, sort_keys=True)


@pytest.mark.slow
def test_external_controller_gives_the_same_result_as_the_built_in_one(net, tmp_path):
    sim, agents = net
    config = load_scenario(SCENARIO, TINY)
    agent = AgentClient(
        agents, "same-result", "swarm", make_policy=lambda: projective_policy(config)
    )
    try:
        # a timeout no live answer comes near, even on a loaded machine
        overrides = ["controller.kind=zenoh", "controller.timeout_s=30"]
        remote = run(tmp_path, "remote", overrides, sim, "same-result")
    finally:
        agent.close()
    local = run(tmp_path, "local", [])
    assert agent.steps["same-result"] > 50 and not agent.errors
    assert comparable(remote) == comparable(local)


def silent_after(config, n: int):
    def make():
        inner = projective_policy(config)
        return lambda step, t, obs: inner(step, t, obs) if step <= n else None

    return make


def test_agent_that_stops_answering_aborts_with_a_clear_message(net, tmp_path):
    sim, agents = net
    config = load_scenario(SCENARIO, TINY)
    agent = AgentClient(agents, "abort-test", "swarm", make_policy=silent_after(config, 20))
    try:
        with pytest.raises(LockStepTimeout, match=r"swarm.*step 21") as info:
            run(
                tmp_path,
                "abort",
                ["controller.kind=zenoh", "controller.timeout_s=2.0"],
                sim,
                "abort-test",
            )
    finally:
        agent.close()
    assert "abort" in str(info.value)
    result = json.loads((tmp_path / "abort.partial" / "result.json").read_text())
    assert result["status"] == "failed" and "LockStepTimeout" in result["error"]
    assert "ModelError" not in result["error"] and "Traceback" not in result["error"]


@pytest.mark.slow
def test_hold_keeps_the_last_wheel_speeds_and_finishes(net, tmp_path):
    sim, agents = net
    config = load_scenario(SCENARIO, TINY)
    agent = AgentClient(agents, "hold-test", "swarm", make_policy=silent_after(config, 20))
    # 1.2 s at 20 Hz: steps 0..23, the agent answers 0..20 well within the generous timeout
    # and stays silent for 21..23, each held after one timeout
    overrides = [
        "controller.kind=zenoh",
        "controller.timeout_s=1.0",
        "controller.on_timeout=hold",
        "sim.duration=1.2",
    ]
    try:
        result = run(tmp_path, "hold", overrides, sim, "hold-test")
    finally:
        agent.close()
    assert result["status"] == "ok"
    sim = next(s["verification"] for s in result["solutions"] if s.get("verification"))
    assert sim["lockstep"] == {"held_steps": 3, "first_held_step": 21}


@pytest.mark.slow
def test_cli_refuses_a_lockstep_scenario_without_zenoh(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "tools.cli",
            "run",
            str(SCENARIO),
            "--out",
            str(tmp_path / "r"),
            "--set",
            "controller.kind=zenoh",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 2
    assert "controller.kind is zenoh" in done.stderr and "--zenoh" in done.stderr
    assert "Traceback" not in done.stderr
