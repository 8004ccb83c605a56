"""Lock-step protocol over a real router: a 1D point-mass plant (stepped here in Python: this
tests the protocol, not physics) driven by external agents on their own sessions.

No test here depends on speed: live answers get a timeout (1-2 s) far longer than a loopback
round trip even on a loaded machine, and only deliberately silent agents time out. Speed is
measured by `python -m tools.bench.lockstep`."""

import pytest
import zenoh

from bridge.zenoh_cosim import AgentClient, LockStepController, LockStepTimeout
from tests.conftest import router_and_two_sessions, wait_until

DT = 0.01
AGENTS = ("a", "b")


def pd(step, t, obs):
    return -4.0 * obs["x"] - 2.0 * obs["v"]


def plant(controller, steps):
    """Semi-implicit Euler on x'' = u for each agent; returns the trajectory of (x, v)."""
    state = {"a": [1.0, 0.0], "b": [-0.5, 0.2]}
    log = []
    for k in range(steps):
        obs = {agent: {"x": x, "v": v} for agent, (x, v) in state.items()}
        actions = controller(k, k * DT, obs)
        for agent, (x, v) in state.items():
            v = v + DT * float(actions[agent])
            state[agent] = [x + DT * v, v]
        log.append({agent: tuple(s) for agent, s in state.items()})
    return log


def local_controller(step, t, obs):
    return {agent: pd(step, t, obs[agent]) for agent in AGENTS}


@pytest.fixture
def net():
    yield from router_and_two_sessions()


def agent_policy(agent, silent_after=None):
    def policy(step, t, obs):
        if silent_after is not None and step > silent_after:
            return None
        return pd(step, t, obs[agent])

    return policy


def start(sim_session, agent_session, run_id, silent_after=None, **kw):
    clients = [
        AgentClient(agent_session, run_id, a, agent_policy(a, silent_after if a == "b" else None))
        for a in AGENTS
    ]
    ctl = LockStepController(sim_session, run_id, AGENTS, **kw)
    # both agents subscribed on one session before this, so once the router reports one of
    # them to the controller's publisher it has both (declarations on a link arrive in order)
    assert ctl.wait_for_agents(10.0)
    return ctl, clients


def test_lock_step_equals_the_built_in_controller(net):
    ctl, clients = start(*net, "ls-1", timeout_s=2.0, on_timeout="abort")
    remote = plant(ctl, 300)
    assert remote == plant(local_controller, 300)  # JSON round-trips floats exactly
    # every answer is counted by the time the step it answers has returned
    assert ctl.timeouts == [] and all(c.steps_answered == 300 for c in clients)
    ctl.close()


def test_hold_reuses_the_last_action_of_a_silent_agent(net):
    ctl, _ = start(*net, "ls-2", silent_after=10, timeout_s=1.0, on_timeout="hold")
    seen = []

    def spy(step, t, obs):
        actions = ctl(step, t, obs)
        seen.append(actions)
        return actions

    plant(spy, 13)
    held = seen[10]["b"]
    assert all(s["b"] == held for s in seen[11:])
    assert ctl.timeouts == [(11, "b"), (12, "b")]
    assert seen[12]["a"] != seen[11]["a"]  # the live agent keeps answering
    ctl.close()


def test_abort_names_the_agent_and_the_step(net):
    ctl, _ = start(*net, "ls-3", silent_after=5, timeout_s=1.0, on_timeout="abort")
    with pytest.raises(LockStepTimeout, match=r"agent 'b' sent no action for step 6 within 1 s"):
        plant(ctl, 20)
    ctl.close()


def test_hold_without_any_action_yet_aborts_clearly(net):
    sim, _ = net
    ctl = LockStepController(sim, "ls-4", ["ghost"], timeout_s=0.05, on_timeout="hold")
    with pytest.raises(LockStepTimeout, match="no action to hold yet"):
        ctl(0, 0.0, {})
    ctl.default_action = 0.0
    assert ctl(1, 0.01, {}) == {"ghost": 0.0}
    ctl.close()


def test_stale_and_malformed_answers_are_ignored(net):
    sim, other = net
    got: list[bytes] = []
    spy = sim.declare_subscriber("cosim/ls-5/cosim/act/*", lambda s: got.append(s.payload))
    ctl = LockStepController(sim, "ls-5", ["a"], timeout_s=0.1, on_timeout="abort")
    answer = other.declare_publisher(
        "cosim/ls-5/cosim/act/a", congestion_control=zenoh.CongestionControl.BLOCK
    )
    # declared after the spy on the same session: matched means the router has both
    assert wait_until(lambda: answer.matching_status.matching)
    answer.put(b'{"step": 0, "action": 1.0}')  # before step 0 is asked
    answer.put(b"not json")
    answer.put(b'{"action": 1.0}')  # no step
    # samples are handed to a session's subscribers in order: once the spy has the third,
    # the controller has seen (and dropped) the stale one
    assert wait_until(lambda: len(got) == 3)
    with pytest.raises(LockStepTimeout):
        ctl(0, 0.0, {})
    ctl.close()
    answer.undeclare()
    spy.undeclare()
