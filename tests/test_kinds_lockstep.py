"""Built from the registry: every kind that can be driven in lock step (its config gives a
`lockstep()` spec with `controller.kind=zenoh`) runs with its own `agent_policy()` as the
external agent over a real router on loopback, and its result.json equals the in-process
run's: the observation carries all the built-in controller needs and the action all it sets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bridge.zenoh_cosim import AgentClient, lockstep_for
from sim.core import registry
from sim.core.scenario import ScenarioError, parse_scenario
from tests.conftest import router_and_two_sessions
from tools.kind_check import example_text
from tools.runner import RunOptions, run_config

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("test_kinds_lockstep")]  # fixtures once
TIMEOUT = "controller.timeout_s=60"  # no live answer is that late, even on a loaded machine


def lockstep_config(kind: str, controller: str = "zenoh"):
    """The kind's example with its smoke settings, driven by `controller`; None if the kind
    has no lock step."""
    spec = registry.spec(kind)
    text, where = example_text(spec)
    try:
        config = parse_scenario(
            text, where, [*spec.smoke, f"controller.kind={controller}", TIMEOUT]
        )
    except ScenarioError:  # no `controller` section: the kind is never driven from outside
        return None
    return config if controller != "zenoh" or config.lockstep() is not None else None


DRIVEN = [k for k in registry.names() if lockstep_config(k) is not None]


def test_the_kinds_with_a_controller_are_driven_in_lock_step():
    assert {"swarm_capture", "push", "rover", "biped"} <= set(DRIVEN)


@pytest.fixture(scope="module")
def net():
    yield from router_and_two_sessions()


def comparable(result: dict) -> str:
    return json.dumps({k: v for k, v in result.items() if k != "timing"}, sort_keys=True)


@pytest.mark.parametrize("kind", DRIVEN)
def test_the_kinds_own_policy_over_zenoh_gives_the_in_process_result(kind, net, tmp_path: Path):
    sim, agents = net
    remote_config = lockstep_config(kind)
    spec = remote_config.lockstep()
    local_config = lockstep_config(kind, "builtin")
    assert local_config.lockstep() is None
    cls = registry.kind_class(kind)
    run_id = f"ls-{kind.replace('_', '-')}"
    agent = AgentClient(
        agents, run_id, spec.agent, make_policy=lambda: cls(remote_config).agent_policy()
    )
    options = RunOptions(out=tmp_path / "remote", rerun=False, plots=False, run_id=run_id)
    options.controller = lockstep_for(remote_config, sim, run_id)
    try:
        assert options.controller.wait_for_agent()
        remote = run_config(remote_config, options).result
    finally:
        options.controller.close()
        agent.close()
    local = run_config(
        local_config, RunOptions(out=tmp_path / "local", rerun=False, plots=False, run_id=run_id)
    ).result
    assert not agent.errors
    assert agent.steps[run_id] > 0
    assert comparable(remote) == comparable(local)
