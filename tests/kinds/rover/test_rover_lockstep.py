"""An external agent drives the Exudyn rover in lock step over Zenoh (a real in-process
router): the simulation waits for its answer every control step, and an agent running the
built-in follower on the observations alone reproduces the in-process drive exactly."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.zenoh_cosim import AgentClient, LockStepController
from sim.kinds.rover.drive import simulate
from sim.kinds.rover.follower import PathFollower
from sim.kinds.rover.terrain import build_terrain
from tests.conftest import router_and_two_sessions

pytestmark = pytest.mark.slow
LINE = np.column_stack([np.linspace(2.0, 10.0, 33), np.full(33, 4.0)])


@pytest.fixture
def sessions():
    yield from router_and_two_sessions()


def test_agent_over_zenoh_drives_like_the_builtin_follower(flat, sessions) -> None:
    sim_session, agent_session = sessions
    agent = AgentClient(agent_session, "rover-ls", "rover", PathFollower(LINE, flat))
    lock = LockStepController(sim_session, "rover-ls", ["rover"], timeout_s=5.0, on_timeout="abort")
    try:
        assert lock.wait_for_agents(5.0)
        remote = simulate(
            flat,
            build_terrain(flat),
            LINE,
            controller=lambda k, t, obs: lock(k, t, obs)["rover"],
            duration=4.0,
        )
    finally:
        lock.close()
        agent.close()
    local = simulate(flat, build_terrain(flat), LINE, duration=4.0)
    assert not agent.errors
    assert agent.steps_answered == len(remote.records) == len(local.records)
    assert remote.records == local.records
