"""The lock-step protocol of bridge.zenoh_cosim against hand-written agents over one real
router (module-scoped: opened once, each test on a run id of its own).

The agents here are raw publishers and subscribers, not `AgentClient`, so a test decides
exactly what is answered and when. Nothing waits on the clock: an agent acts when it has seen
the observation it reacts to, and "the simulation has received answer X" is known from a spy
subscriber on the simulation's session that sees X and then a marker sent after it (a
session hands samples to its subscribers in order). Timeouts of steps that must be answered
are 60 s; only steps no agent answers run into their (short) timeout.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import threading
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import pytest
import zenoh
from jsonschema.exceptions import SchemaError

from bridge.zenoh_cosim import (
    AgentClient,
    LockStepController,
    LockStepTimeout,
    RemoteAgent,
    act_key,
    lockstep_for,
    obs_key,
)
from bridge.zenoh_session import open_client, open_router
from sim.core.kind import LockStepSpec
from tests.conftest import wait_until

LIVE = 60.0  # the timeout of a step that will be answered: never reached
SILENT = 0.2  # the timeout of a step nobody answers
MARKER = b"marker: not an answer"


@pytest.fixture(scope="module")
def shared_router():
    router = open_router()
    yield router
    router.close()


@pytest.fixture(scope="module")
def net(shared_router):
    """(simulation session, agent session) on one router for the whole module."""
    sim, agents = open_client(shared_router.endpoint), open_client(shared_router.endpoint)
    yield sim.session, agents.session
    sim.close()
    agents.close()


@pytest.fixture(autouse=True)
def live_timeout():
    """Under mutation testing (mutmut sets MUTANT_UNDER_TEST once it has forked for a mutant,
    after the module was imported) a mutant that loses answers would wait out LIVE in the
    test it breaks: there it is 10 s, still far beyond a loopback round trip."""
    global LIVE
    LIVE = 10.0 if os.environ.get("MUTANT_UNDER_TEST") else 60.0
    yield


_OPEN: list[Any] = []


def keep(entity: Any) -> Any:
    """`entity`, closed when the test ends even if it fails (a client left answering on the
    shared router would answer the next tests' runs)."""
    _OPEN.append(entity)
    return entity


@pytest.fixture(autouse=True)
def close_what_was_kept():
    yield
    while _OPEN:
        entity = _OPEN.pop()
        if entity is not None:
            with contextlib.suppress(Exception):
                entity.close()


class Spy:
    """Every payload on a key, as received by a session (the simulation's, for answers)."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.samples: list[zenoh.Sample] = []
        self._changed = threading.Condition()
        self._sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self._changed:
            self.samples.append(sample)
            self._changed.notify_all()

    @property
    def payloads(self) -> list[bytes]:
        with self._changed:
            return [s.payload.to_bytes() for s in self.samples]

    def wait(self, predicate: Callable[[list[bytes]], bool], timeout_s: float = 60.0) -> bool:
        with self._changed:
            return self._changed.wait_for(
                lambda: predicate([s.payload.to_bytes() for s in self.samples]), timeout_s
            )

    def close(self) -> None:
        with contextlib.suppress(Exception):  # closed twice
            self._sub.undeclare()


class Agent:
    """One agent by hand: sees the run's observations, answers when and what the test says."""

    def __init__(self, session: zenoh.Session, run_id: str, name: str) -> None:
        self.observations = Spy(session, obs_key(run_id))
        self.pub = session.declare_publisher(
            act_key(run_id, name), congestion_control=zenoh.CongestionControl.BLOCK
        )

    def answer(self, step: Any, action: Any) -> None:
        self.pub.put(json.dumps({"step": step, "action": action}).encode())

    def put(self, raw: bytes) -> None:
        self.pub.put(raw)

    def wait_obs(self, step: int) -> dict:
        """The observation of `step`, once it has arrived."""
        assert self.observations.wait(
            lambda got: any(json.loads(p)["step"] == step for p in got)
        ), f"no observation of step {step}"
        return next(m for p in self.observations.payloads if (m := json.loads(p))["step"] == step)

    def close(self) -> None:
        self.observations.close()
        with contextlib.suppress(Exception):  # closed twice
            self.pub.undeclare()


def controller(sim, run_id, agents, **kw) -> LockStepController:
    return LockStepController(sim, run_id, agents, **kw)


def connected(ctl: LockStepController, *agents: Agent) -> None:
    """Both directions routed: the agents see observations, the controller their answers."""
    assert ctl.wait_for_agents(LIVE)
    for agent in agents:
        assert wait_until(lambda a=agent: a.pub.matching_status.matching)


class Background:
    """A script run beside the blocking controller call; its failure is re-raised at join."""

    def __init__(self, script: Callable[[], None]) -> None:
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(script,), daemon=True)
        self._thread.start()

    def _run(self, script: Callable[[], None]) -> None:
        try:
            script()
        except BaseException as exc:
            self.error = exc

    def join(self) -> None:
        self._thread.join(LIVE)
        assert not self._thread.is_alive()
        if self.error is not None:
            raise self.error


def seen_in_order(spy: Spy, agent: Agent, *raw: bytes) -> None:
    """Send `raw` then the marker, and wait until the simulation's session has the marker:
    by then the controller has handled every payload before it."""
    for payload in raw:
        agent.put(payload)
    agent.put(MARKER)
    assert spy.wait(lambda got: MARKER in got)


def answer(step: int, action: Any) -> bytes:
    return json.dumps({"step": step, "action": action}).encode()


# -- the named bug: a late answer for step k used at step k+1 ---------------------------------


def test_a_late_answer_to_a_timed_out_step_is_not_used_for_the_next(net) -> None:
    """Step 1 times out (held); the agent's late answer to step 1 arrives while step 2 is open
    and must be ignored there; the answer naming step 2 is the one used."""
    sim, other = net
    run = "late-answer"
    spy = keep(Spy(sim, act_key(run, "a")))
    ctl = keep(controller(sim, run, ["a"], timeout_s=LIVE, on_timeout="hold"))
    agent = keep(Agent(other, run, "a"))
    connected(ctl, agent)

    first = Background(lambda: (agent.wait_obs(0), agent.answer(0, "a0")))
    assert ctl(0, 0.0, {"x": 0.0}) == {"a": "a0"}
    first.join()

    ctl.timeout_s = SILENT  # nobody answers step 1 in time
    assert ctl(1, 0.1, {"x": 1.0}) == {"a": "a0"}
    assert ctl.timeouts == [(1, "a")]

    def late_then_fresh() -> None:
        agent.wait_obs(2)  # step 2 is open
        seen_in_order(spy, agent, answer(1, "late for 1"))  # the controller has it now
        agent.answer(2, "fresh for 2")

    ctl.timeout_s = LIVE
    script = Background(late_then_fresh)
    assert ctl(2, 0.2, {"x": 2.0}) == {"a": "fresh for 2"}
    script.join()
    assert ctl.timeouts == [(1, "a")]  # step 2 was answered, not held
    ctl.close()
    agent.close()
    spy.close()


def test_a_late_answer_alone_leaves_the_open_step_held(net) -> None:
    """With only a late answer (for the step before) while a step is open, the step times out
    and holds the last action used; the late one is never used."""
    sim, other = net
    run = "late-alone"
    open_at_arrival: list[int | None] = []
    ctl = keep(controller(sim, run, ["a"], timeout_s=LIVE, on_timeout="hold", default_action="d"))

    def note(sample: zenoh.Sample) -> None:  # which step was open when the late one came
        open_at_arrival.append(ctl._step)

    late = sim.declare_subscriber(act_key(run, "a"), note)
    agent = keep(Agent(other, run, "a"))
    connected(ctl, agent)
    step = 0
    # the late answer must reach the simulation while the step is open to test anything: if
    # a loaded machine delays it past the step's timeout, try again with a longer one
    for timeout_s in (0.5, 4.0, LIVE):
        ctl.timeout_s = SILENT
        assert ctl(step, 0.0, {}) == {"a": "d"}  # silent: the default action is held
        ctl.timeout_s = timeout_s
        script = Background(
            lambda s=step: (agent.wait_obs(s + 1), agent.answer(s, f"late for {s}"))
        )
        open_at_arrival.clear()
        got = ctl(step + 1, 0.1, {})
        script.join()
        assert got == {"a": "d"}, got
        assert ctl.timeouts[-2:] == [(step, "a"), (step + 1, "a")]
        if wait_until(lambda: open_at_arrival, LIVE) and open_at_arrival[0] == step + 1:
            break
        step += 2
    else:  # pragma: no cover - the machine never delivered in 60 s
        pytest.fail("the late answer never arrived while the next step was open")
    ctl.close()
    agent.close()
    late.undeclare()


# -- timeouts: hold and abort -----------------------------------------------------------------


def test_abort_names_the_silent_agent_and_the_step(net) -> None:
    """on_timeout abort: the agent that did not answer, and the step, in message and fields;
    the agent that answered is not blamed."""
    sim, other = net
    run = "abort-names"
    ctl = keep(controller(sim, run, ["a", "b"], timeout_s=LIVE, on_timeout="abort"))
    a, b = keep(Agent(other, run, "a")), keep(Agent(other, run, "b"))
    connected(ctl, a, b)
    both = Background(lambda: (a.wait_obs(3), a.answer(3, 1.5), b.answer(3, -1.5)))
    assert ctl(3, 0.3, {}) == {"a": 1.5, "b": -1.5}
    both.join()
    ctl.timeout_s = 0.25
    only_a = Background(lambda: (a.wait_obs(4), a.answer(4, 2.5)))
    with pytest.raises(LockStepTimeout) as info:
        ctl(4, 0.4, {})
    only_a.join()
    assert str(info.value) == (
        "lock-step: agent 'b' sent no action for step 4 within 0.25 s (on_timeout: abort)"
    )
    assert (info.value.agent, info.value.step) == ("b", 4)
    assert ctl.timeouts == []  # abort holds nothing
    ctl.close()
    a.close()
    b.close()


def test_hold_uses_each_agents_own_last_action_and_warns_once(net) -> None:
    """hold: a silent agent gets its own last action, the live one its fresh answer; one
    warning (the first), every held step recorded."""
    sim, other = net
    run = "hold-own"
    warnings: list[str] = []
    ctl = keep(
        controller(sim, run, ["a", "b"], timeout_s=LIVE, on_timeout="hold", warn=warnings.append)
    )
    a, b = keep(Agent(other, run, "a")), keep(Agent(other, run, "b"))
    connected(ctl, a, b)
    both = Background(lambda: (a.wait_obs(0), a.answer(0, [1, 2]), b.answer(0, [3, 4])))
    assert ctl(0, 0.0, {}) == {"a": [1, 2], "b": [3, 4]}
    both.join()
    ctl.timeout_s = SILENT
    for k in (1, 2):
        only_a = Background(lambda k=k: (a.wait_obs(k), a.answer(k, [10 * k, 0])))
        assert ctl(k, 0.1 * k, {}) == {"a": [10 * k, 0], "b": [3, 4]}
        only_a.join()
    assert ctl.timeouts == [(1, "b"), (2, "b")]
    assert warnings == [
        "lock-step: agent 'b' sent no action for step 1 within 0.2 s; holding its last "
        "action (on_timeout: hold)"
    ]
    ctl.close()
    a.close()
    b.close()


def test_hold_falls_back_to_the_default_then_to_an_abort(net) -> None:
    """hold before any answer: the default action if there is one, else a clear timeout."""
    sim, _ = net
    ctl = keep(controller(sim, "hold-default", ["ghost"], timeout_s=SILENT, on_timeout="hold"))
    with pytest.raises(LockStepTimeout) as info:
        ctl(0, 0.0, {})
    assert str(info.value) == (
        "lock-step: agent 'ghost' sent no action for step 0 within 0.2 s "
        "(on_timeout: hold, but no action to hold yet)"
    )
    ctl.default_action = {"w": 0.0}
    assert ctl(1, 0.05, {}) == {"ghost": {"w": 0.0}}
    assert ctl.timeouts == [(1, "ghost")]
    ctl.close()


def test_a_zero_default_action_is_still_a_default(net) -> None:
    """A falsy default (0.0) is held like any other; only None means "no default"."""
    sim, _ = net
    ctl = keep(controller(sim, "zero-default", ["ghost"], timeout_s=SILENT, default_action=0.0))
    assert ctl(0, 0.0, {}) == {"ghost": 0.0}
    ctl.close()


def test_no_subscriber_means_no_wait(net) -> None:
    """With nobody subscribed to the observations the step does not wait out its timeout
    (a 60 s timeout here would stall the test, not fail it)."""
    sim, _ = net
    ctl = keep(controller(sim, "nobody-there", ["a"], timeout_s=10 * LIVE, default_action=1))
    assert not ctl.wait_for_agents(SILENT)
    assert [ctl(k, 0.0, {}) for k in range(3)] == [{"a": 1}] * 3
    ctl.close()


# -- what goes over the wire ------------------------------------------------------------------


def test_the_observation_message_and_the_answer_key(net) -> None:
    """The observation is `{"step", "t", "obs"}` JSON on cosim/<run>/cosim/obs, published
    blocking (never dropped); answers are taken from cosim/<run>/cosim/act/<agent>."""
    sim, other = net
    run = "wire-format"
    assert obs_key(run) == "cosim/wire-format/cosim/obs"
    assert act_key(run, "arm") == "cosim/wire-format/cosim/act/arm"
    ctl = keep(controller(sim, run, ("arm",), timeout_s=LIVE))
    assert ctl.agents == ["arm"] and ctl.run_id == run
    assert ctl._publisher.congestion_control == zenoh.CongestionControl.BLOCK
    agent = keep(Agent(other, run, "arm"))
    connected(ctl, agent)
    obs = {"q": [0.25, -1.5], "name": "arm", "nested": {"ok": True}}
    script = Background(lambda: (agent.wait_obs(7), agent.answer(7, {"tau": [1, -2]})))
    assert ctl(7, 0.125, obs) == {"arm": {"tau": [1, -2]}}
    script.join()
    (sample,) = agent.observations.samples
    assert str(sample.key_expr) == obs_key(run)
    assert str(sample.encoding) == "application/json"
    assert json.loads(sample.payload.to_bytes()) == {"step": 7, "t": 0.125, "obs": obs}
    ctl.close()
    agent.close()


def test_a_non_finite_observation_is_refused(net) -> None:
    """NaN is not JSON: the step fails before anything is published."""
    sim, _ = net
    ctl = keep(controller(sim, "nan-obs", ["a"], default_action=0))
    with pytest.raises(ValueError, match="JSON"):
        ctl(0, 0.0, {"x": math.nan})
    ctl.close()


def test_malformed_foreign_and_other_step_answers_are_ignored(net) -> None:
    """Not JSON, no step, no action, not an object, another agent's key, another step: all
    ignored while the step is open; the agent's answer for the step is the one used."""
    sim, other = net
    run = "ignored-answers"
    spy = keep(Spy(sim, act_key(run, "*")))
    ctl = keep(controller(sim, run, ["a"], timeout_s=LIVE, on_timeout="abort"))
    agent, stranger = keep(Agent(other, run, "a")), keep(Agent(other, run, "z"))
    connected(ctl, agent, stranger)

    def script() -> None:
        agent.wait_obs(5)
        stranger.put(answer(5, "from z"))  # an agent the controller does not know
        seen_in_order(
            spy,
            agent,
            b"not json",
            b'{"action": "no step"}',
            b'{"step": 5}',
            b"[5, 1]",
            b'"5"',
            answer(4, "the step before"),
            answer(6, "the step after"),
        )
        agent.answer(5, "right")

    background = Background(script)
    assert ctl(5, 0.5, {}) == {"a": "right"}
    background.join()
    assert ctl.timeouts == []
    ctl.close()
    agent.close()
    stranger.close()
    spy.close()


def test_answers_to_a_closed_step_do_not_carry_into_the_next(net) -> None:
    """Answers are per step: what arrived for step k never counts for step k+1 (which times
    out here, held)."""
    sim, other = net
    run = "per-step"
    ctl = keep(controller(sim, run, ["a"], timeout_s=LIVE, on_timeout="hold"))
    agent = keep(Agent(other, run, "a"))
    connected(ctl, agent)
    script = Background(lambda: (agent.wait_obs(0), agent.answer(0, 4.0)))
    assert ctl(0, 0.0, {}) == {"a": 4.0}
    script.join()
    ctl.timeout_s = SILENT
    assert ctl(1, 0.1, {}) == {"a": 4.0}
    assert ctl.timeouts == [(1, "a")]  # held, not answered by step 0's answer
    ctl.close()
    agent.close()


def test_construction_refuses_bad_settings(net) -> None:
    """Unknown timeout policy, no agents, an agent or run id that is not one key chunk."""
    sim, _ = net
    with pytest.raises(ValueError, match=r"on_timeout must be 'hold' or 'abort', got 'wait'"):
        controller(sim, "bad", ["a"], on_timeout="wait")
    with pytest.raises(ValueError, match=r"^lock-step needs at least one agent$"):
        controller(sim, "bad", [])
    with pytest.raises(ValueError, match="cannot be a Zenoh key chunk"):
        controller(sim, "bad", ["a/b"])
    with pytest.raises(ValueError, match="cannot be a Zenoh key chunk"):
        controller(sim, "ctl", ["a"])


def test_close_stops_listening_and_twice_is_once(net) -> None:
    """After close() the controller neither listens for answers nor counts as a subscriber."""
    sim, other = net
    ctl = keep(controller(sim, "closing", ["a"]))
    # the defaults: a second to answer, then hold, nothing to hold before a first answer
    assert (ctl.timeout_s, ctl.on_timeout, ctl.default_action) == (1.0, "hold", None)
    agent = keep(Agent(other, "closing", "a"))
    connected(ctl, agent)
    ctl.close()
    ctl.close()
    assert wait_until(lambda: not agent.pub.matching_status.matching)
    agent.close()


def test_wait_for_agents_sees_a_late_subscriber(net) -> None:
    """wait_for_agents is True once an agent subscribes, even one that comes after the call."""
    sim, other = net
    ctl = keep(controller(sim, "late-subscriber", ["a"]))
    came: list[Agent] = []
    later = threading.Timer(0.05, lambda: came.append(keep(Agent(other, "late-subscriber", "a"))))
    later.start()
    assert ctl.wait_for_agents(LIVE)
    later.join()
    ctl.close()
    came[0].close()


# -- AgentClient ------------------------------------------------------------------------------


def drive(ctl: LockStepController, steps: range, obs: Callable[[int], dict] | None = None) -> list:
    return [ctl(k, 0.01 * k, obs(k) if obs else {}) for k in steps]


def test_agent_client_answers_its_run_and_counts_every_answer(net) -> None:
    """An AgentClient for one run answers it with its policy (step, t, obs as sent), not
    another run; its answers are counted per run."""
    sim, other = net
    seen: list[tuple] = []

    def policy(step, t, obs):
        seen.append((step, t, obs))
        return {"u": -2.0 * obs["x"] + step}

    client = keep(AgentClient(other, "client-own", "a", policy))
    mine = keep(controller(sim, "client-own", ["a"], timeout_s=LIVE, on_timeout="abort"))
    theirs = keep(controller(sim, "client-other", ["a"], timeout_s=SILENT, default_action="none"))
    assert mine.wait_for_agents(LIVE)
    got = drive(mine, range(4), lambda k: {"x": 0.5 * k})
    assert got == [{"a": {"u": -1.0 * k + k}} for k in range(4)]
    assert seen == [(k, 0.01 * k, {"x": 0.5 * k}) for k in range(4)]
    assert client.steps == {"client-own": 4} and client.steps_answered == 4
    assert theirs(0, 0.0, {"x": 1.0}) == {"a": "none"}  # not its run: never answered
    assert theirs.timeouts == [(0, "a")]
    assert client.errors == []
    pub = client._publishers["client-own"]
    assert pub.congestion_control == zenoh.CongestionControl.BLOCK
    assert str(pub.encoding) == "application/json"
    client.close()
    mine.close()
    theirs.close()


def test_agent_client_for_every_run_keeps_a_policy_per_simulation(net) -> None:
    """run_id None with make_policy: each run gets its own policy, made again at step 0 of
    each simulation, so step numbers and state start afresh; counts per run and in total."""
    sim, other = net
    made: list[list[int]] = []

    def make_policy():
        steps: list[int] = []
        made.append(steps)

        def policy(step, t, obs):
            steps.append(step)
            return len(steps)  # state carried within one simulation only

        return policy

    client = keep(AgentClient(other, None, "a", make_policy=make_policy))
    one = keep(controller(sim, "every-run-1", ["a"], timeout_s=LIVE, on_timeout="abort"))
    two = keep(controller(sim, "every-run-2", ["a"], timeout_s=LIVE, on_timeout="abort"))
    assert one.wait_for_agents(LIVE) and two.wait_for_agents(LIVE)
    assert drive(one, range(3)) == [{"a": 1}, {"a": 2}, {"a": 3}]
    assert drive(two, range(2)) == [{"a": 1}, {"a": 2}]
    assert drive(one, range(2)) == [{"a": 1}, {"a": 2}]  # the run's second simulation
    assert made == [[0, 1, 2], [0, 1], [0, 1]]
    assert client.steps == {"every-run-1": 5, "every-run-2": 2}
    assert client.steps_answered == 7
    assert sorted(client._publishers) == ["every-run-1", "every-run-2"]
    client.close()
    one.close()
    two.close()


def test_agent_client_started_mid_run_makes_its_policy_at_once(net) -> None:
    """A client that first sees step 3 of a run (it joined late) still gets a policy."""
    sim, other = net
    made: list[int] = []

    def make_policy():
        made.append(1)
        return lambda step, t, obs: step * 10

    client = keep(AgentClient(other, "mid-run", "a", make_policy=make_policy))
    ctl = keep(controller(sim, "mid-run", ["a"], timeout_s=LIVE, on_timeout="abort"))
    assert ctl.wait_for_agents(LIVE)
    assert drive(ctl, range(3, 6)) == [{"a": 30}, {"a": 40}, {"a": 50}]
    assert made == [1]
    client.close()
    ctl.close()


def test_a_shared_policy_serves_every_run(net) -> None:
    """run_id None with one policy: the same policy answers every run."""
    sim, other = net
    client = keep(AgentClient(other, None, "a", lambda step, t, obs: [step, obs["run"]]))
    one = keep(controller(sim, "shared-1", ["a"], timeout_s=LIVE, on_timeout="abort"))
    two = keep(controller(sim, "shared-2", ["a"], timeout_s=LIVE, on_timeout="abort"))
    assert one.wait_for_agents(LIVE) and two.wait_for_agents(LIVE)
    assert one(0, 0.0, {"run": 1}) == {"a": [0, 1]}
    assert two(5, 0.0, {"run": 2}) == {"a": [5, 2]}
    assert client.steps == {"shared-1": 1, "shared-2": 1}
    client.close()
    one.close()
    two.close()


def test_a_silent_or_broken_policy_shows_as_timeouts_and_errors(net) -> None:
    """A policy that returns None sends nothing; one that raises, or returns NaN, is noted in
    `errors` (run id, type, message) and its step is not counted."""
    sim, other = net

    def policy(step, t, obs):
        if step == 1:
            return None
        if step == 2:
            raise RuntimeError("planner lost")
        if step == 3:
            return math.nan
        return step

    client = keep(AgentClient(other, "broken", "a", policy))
    ctl = keep(controller(sim, "broken", ["a"], timeout_s=LIVE, on_timeout="hold"))
    assert ctl.wait_for_agents(LIVE)
    assert ctl(0, 0.0, {}) == {"a": 0}
    ctl.timeout_s = SILENT
    assert drive(ctl, range(1, 4)) == [{"a": 0}] * 3
    assert ctl.timeouts == [(1, "a"), (2, "a"), (3, "a")]
    ctl.timeout_s = LIVE
    assert ctl(4, 0.0, {}) == {"a": 4}
    assert client.steps == {"broken": 2}
    assert client.errors[0] == "broken: RuntimeError: planner lost"
    assert client.errors[1].startswith("broken: ValueError: Out of range float values")
    assert len(client.errors) == 2
    client.close()
    ctl.close()


def test_an_answer_that_cannot_be_sent_is_not_counted(net, shared_router) -> None:
    """put() failing (its publisher gone under it) is an error, and the step is uncounted."""
    sim, _ = net
    own = keep(open_client(shared_router.endpoint))
    client = keep(AgentClient(own.session, "unsent", "a", lambda step, t, obs: 1.0))
    ctl = keep(controller(sim, "unsent", ["a"], timeout_s=LIVE, on_timeout="abort"))
    assert ctl.wait_for_agents(LIVE)
    assert drive(ctl, range(2)) == [{"a": 1.0}] * 2
    publisher = client._publishers["unsent"]
    publisher.undeclare()  # the next put() fails
    ctl.timeout_s = SILENT
    with pytest.raises(LockStepTimeout):
        ctl(2, 0.0, {})
    assert wait_until(lambda: len(client.errors) == 1)
    assert client.errors[0].startswith("unsent: ")
    assert client.steps == {"unsent": 2}
    client.close()
    ctl.close()
    own.close()


def test_agent_client_needs_exactly_one_of_policy_and_make_policy(net) -> None:
    """Neither, or both: refused before anything is declared."""
    _, other = net
    with pytest.raises(ValueError, match=r"^give either policy or make_policy$"):
        AgentClient(other, "x", "a")
    with pytest.raises(ValueError, match=r"^give either policy or make_policy$"):
        AgentClient(other, "x", "a", lambda *a: 0, make_policy=lambda: lambda *a: 0)
    with pytest.raises(ValueError, match="cannot be a Zenoh key chunk"):
        AgentClient(other, "x", "a/b", lambda *a: 0)
    with pytest.raises(ValueError, match="cannot be a Zenoh key chunk"):
        AgentClient(other, "x y", "a", lambda *a: 0)


def test_agent_client_close_unsubscribes(net) -> None:
    """After close() the client is no subscriber of the observations any more."""
    sim, other = net
    client = keep(AgentClient(other, "client-close", "a", lambda *a: 0))
    ctl = keep(controller(sim, "client-close", ["a"], timeout_s=LIVE))
    assert ctl.wait_for_agents(LIVE)
    assert ctl(0, 0.0, {}) == {"a": 0}
    client.close()
    client.close()
    assert wait_until(lambda: not ctl._publisher.matching_status.matching)
    ctl.close()


# -- RemoteAgent: the kinds' lock-step controller ---------------------------------------------

WHEELS = {
    "type": "object",
    "properties": {
        "wheels": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
    },
    "required": ["wheels"],
}


def spec(**kw) -> LockStepSpec:
    fields: dict[str, Any] = {
        "agent": "rover",
        "timeout_s": LIVE,
        "on_timeout": "abort",
        "wait_s": LIVE,
        "observation_schema": {"type": "object"},
        "action_schema": WHEELS,
    }
    return LockStepSpec(**(fields | kw))


def remote_run(net, run: str, actions: list[Any], **kw) -> tuple[RemoteAgent, list]:
    """A RemoteAgent on `run` whose agent answers step k with actions[k]; the steps' results
    (or the exception of the first that failed)."""
    sim, other = net
    seen: list[tuple] = []

    def policy(step, t, obs):
        seen.append((step, t, obs))
        return actions[step]

    client = keep(AgentClient(other, run, "rover", policy))
    remote = keep(RemoteAgent(sim, run, spec(**kw)))
    assert remote.wait_for_agent()
    out: list[Any] = []
    try:
        for k in range(len(actions)):
            out.append(remote(k, 0.05 * k, {"k": k}))
    except (ValueError, LockStepTimeout) as exc:
        out.append(exc)
    finally:
        client.close()
        remote.close()
    # the agent saw each step's time and observation as the simulation gave them
    assert seen == [(k, 0.05 * k, {"k": k}) for k in range(len(seen))]
    return remote, out


def test_remote_agent_returns_valid_actions_and_reports_no_holds(net) -> None:
    """Valid actions come back as sent; `held` is None while every step was answered."""
    remote, out = remote_run(net, "remote-ok", [{"wheels": [1.0, -1.0]}, {"wheels": [0, 2]}])
    assert out == [{"wheels": [1.0, -1.0]}, {"wheels": [0, 2]}]
    assert remote.held is None
    assert remote.agent == "rover" and remote.wait_s == LIVE


@pytest.mark.parametrize(
    ("action", "where", "what"),
    [
        ({"wheels": [1.0, "fast"]}, "wheels/1", "'fast' is not of type 'number'"),
        ({"wheels": [1.0]}, "wheels", "is too short"),
        ({"speed": 1.0}, "<action>", "'wheels' is a required property"),
        ([1.0, 2.0], "<action>", "is not of type 'object'"),
    ],
)
def test_a_bad_action_fails_naming_the_field(net, action, where, what) -> None:
    """An action off the kind's schema fails the step with agent, step and the field's path."""
    run = "remote-bad-" + where.replace("/", "-").strip("<>")
    _, out = remote_run(net, run, [{"wheels": [0.0, 0.0]}, action])
    assert out[0] == {"wheels": [0.0, 0.0]}
    error = out[1]
    assert isinstance(error, ValueError) and not isinstance(error, LockStepTimeout)
    text = str(error)
    assert text.startswith(
        f"lock-step agent 'rover' answered step 1 with a bad action: {where}: "
    ), text
    assert what in text


def test_remote_agent_reports_held_steps(net) -> None:
    """hold: `held` counts the held steps and names the first (what result.json shows)."""
    sim, other = net
    run = "remote-held"
    answers = {0: {"wheels": [1, 1]}, 3: {"wheels": [2, 2]}}
    client = keep(AgentClient(other, run, "rover", lambda step, t, obs: answers.get(step)))
    remote = keep(RemoteAgent(sim, run, spec(on_timeout="hold", timeout_s=LIVE)))
    assert remote.wait_for_agent()
    assert remote(0, 0.0, {}) == {"wheels": [1, 1]}
    remote.lockstep.timeout_s = SILENT
    assert [remote(k, 0.0, {}) for k in (1, 2)] == [{"wheels": [1, 1]}] * 2
    remote.lockstep.timeout_s = LIVE
    assert remote(3, 0.0, {}) == {"wheels": [2, 2]}
    assert remote.held == {"held_steps": 2, "first_held_step": 1}
    client.close()
    remote.close()


def test_each_simulation_of_a_run_holds_and_reports_on_its_own(net) -> None:
    """One controller verifies several simulations, each from step 0: what was held in the
    first is not reported for the second, and the second's first silent step holds the
    default action, not the first simulation's last one."""
    sim, other = net
    run = "two-simulations"
    silent = {(1, 2), (1, 3), (2, 0)}  # (simulation, step) left unanswered
    simulation = [1]
    client = keep(
        AgentClient(
            other,
            run,
            "rover",
            lambda step, t, obs: (
                None if (simulation[0], step) in silent else {"wheels": [simulation[0], step]}
            ),
        )
    )
    still = {"wheels": [0, 0]}
    remote = keep(RemoteAgent(sim, run, spec(on_timeout="hold", default_action=still)))
    assert remote.wait_for_agent()

    def simulate(steps: int) -> list:
        out = []
        for k in range(steps):
            remote.lockstep.timeout_s = SILENT if (simulation[0], k) in silent else LIVE
            out.append(remote(k, 0.1 * k, {}))
        return out

    assert simulate(4) == [{"wheels": [1, 0]}, {"wheels": [1, 1]}, *[{"wheels": [1, 1]}] * 2]
    assert remote.held == {"held_steps": 2, "first_held_step": 2}
    simulation[0] = 2
    assert simulate(3)[:2] == [still, {"wheels": [2, 1]}]
    assert remote.held == {"held_steps": 1, "first_held_step": 0}
    simulation[0] = 3
    assert simulate(2) == [{"wheels": [3, 0]}, {"wheels": [3, 1]}]
    assert remote.held is None
    assert client.steps == {run: 2 + 2 + 2}


def test_remote_agent_takes_the_specs_default_and_refuses_a_bad_schema(net) -> None:
    """The spec's timeout, policy and default action reach the controller; a schema that is
    not a JSON Schema is refused at once."""
    sim, _ = net
    remote = keep(
        RemoteAgent(
            sim,
            "remote-spec",
            spec(on_timeout="hold", timeout_s=0.3, default_action={"wheels": [0, 0]}),
        )
    )
    ctl = remote.lockstep
    assert (ctl.agents, ctl.timeout_s, ctl.on_timeout) == (["rover"], 0.3, "hold")
    assert ctl.run_id == "remote-spec"
    assert remote(0, 0.0, {}) == {"wheels": [0, 0]}  # nobody listens: the default, no wait
    remote.close()
    aborts = keep(RemoteAgent(sim, "remote-abort", spec(on_timeout="abort", timeout_s=0.4)))
    assert (aborts.lockstep.on_timeout, aborts.lockstep.timeout_s) == ("abort", 0.4)
    assert aborts.lockstep.default_action is None
    with pytest.raises(SchemaError):
        RemoteAgent(sim, "remote-schema", spec(action_schema={"type": "wheel"}))


def test_remote_agent_waits_only_as_long_as_the_spec_says(net) -> None:
    """wait_for_agent: False when nobody subscribes within wait_s, True once an agent does."""
    sim, other = net
    remote = keep(RemoteAgent(sim, "remote-wait", spec(wait_s=SILENT)))
    assert remote.wait_for_agent() is False
    client = keep(AgentClient(other, "remote-wait", "rover", lambda *a: {"wheels": [0, 0]}))
    remote.wait_s = LIVE
    assert remote.wait_for_agent() is True
    client.close()
    remote.close()


def test_lockstep_for_follows_the_scenario(net) -> None:
    """No lock-step spec: None; a spec but no session: the --zenoh hint; else a RemoteAgent."""
    sim, _ = net
    assert lockstep_for(SimpleNamespace(lockstep=lambda: None), None, "r") is None
    asks = SimpleNamespace(lockstep=lambda: spec(agent="swarm"))
    with pytest.raises(
        ValueError, match=r"^the scenario runs in lock step: the run needs --zenoh ENDPOINT$"
    ):
        lockstep_for(asks, None, "r")
    remote = keep(lockstep_for(asks, sim, "lockstep-for"))
    assert isinstance(remote, RemoteAgent) and remote.agent == "swarm"
    assert remote.lockstep.run_id == "lockstep-for"
    remote.close()
