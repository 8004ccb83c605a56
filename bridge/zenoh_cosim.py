"""Lock-step co-simulation over Zenoh: the simulation waits each control step for its agents.

Protocol (JSON payloads, keys under the run):

- the simulation puts `cosim/<run_id>/cosim/obs`: `{"step": k, "t": t, "obs": {...}}`;
- each agent answers on `cosim/<run_id>/cosim/act/<agent>`: `{"step": k, "action": ...}`.

An action is used only for the step it names, so a late answer to step k cannot be mistaken
for step k+1. Missing answers after `timeout_s` follow `on_timeout`: `hold` reuses the agent's
last action (or `default_action` before it has sent one; with neither, it aborts), `abort`
raises `LockStepTimeout` naming the agent and step. Step 0 starts a new simulation (a run
verifies several with one controller): the actions to hold and the held steps start afresh.

`LockStepController` is a plain callable `controller(step, t, obs) -> {agent: action}`, so a
simulation (which must not import `bridge`) takes it injected like any other controller.
`AgentClient` is the other side, for external controllers and tests.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, Literal

import jsonschema_rs
import zenoh
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from bridge import zenoh_wire

OnTimeout = Literal["hold", "abort"]
Policy = Callable[[int, float, dict[str, Any]], Any]


class LockStepTimeout(RuntimeError):
    """An agent did not answer a control step in time (and the policy could not cover it)."""

    def __init__(self, agent: str, step: int, timeout_s: float, why: str) -> None:
        self.agent, self.step = agent, step
        super().__init__(
            f"lock-step: agent {agent!r} sent no action for step {step} within {timeout_s:g} s "
            f"({why})"
        )


def obs_key(run_id: str) -> str:
    return f"{zenoh_wire.PREFIX}/{run_id}/cosim/obs"


def act_key(run_id: str, agent: str) -> str:
    return f"{zenoh_wire.PREFIX}/{run_id}/cosim/act/{agent}"


class LockStepController:
    """Publishes observations and blocks until every agent has answered the same step."""

    def __init__(
        self,
        session: zenoh.Session,
        run_id: str,
        agents: Sequence[str],
        *,
        timeout_s: float = 1.0,
        on_timeout: OnTimeout = "hold",
        default_action: Any = None,
        warn: Callable[[str], None] = lambda m: print(m, file=sys.stderr, flush=True),
    ) -> None:
        if on_timeout not in ("hold", "abort"):
            raise ValueError(f"on_timeout must be 'hold' or 'abort', got {on_timeout!r}")
        if not agents:
            raise ValueError("lock-step needs at least one agent")
        for agent in agents:
            zenoh_wire.check_run_id(agent)  # one key chunk, same rules as a run id
        self.run_id = zenoh_wire.check_run_id(run_id)
        self.agents = list(agents)
        self.timeout_s = timeout_s
        self.on_timeout = on_timeout
        self.default_action = default_action
        self.warn = warn
        self.timeouts: list[tuple[int, str]] = []  # (step, agent) held in this simulation
        self._last: dict[str, Any] = {}
        self._answers: dict[str, Any] = {}
        self._step: int | None = None
        self._cond = threading.Condition()
        self._publisher = session.declare_publisher(
            obs_key(run_id),
            encoding=zenoh.Encoding.APPLICATION_JSON,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        self._subscriber = session.declare_subscriber(
            f"{zenoh_wire.PREFIX}/{run_id}/cosim/act/*", self._on_action
        )

    def _on_action(self, sample: zenoh.Sample) -> None:
        agent = str(sample.key_expr).rsplit("/", 1)[-1]
        try:
            message = json.loads(sample.payload.to_bytes())
            step = message["step"]
            action = message["action"]
        except (ValueError, KeyError, TypeError):
            return  # malformed answers are ignored; the step times out if none is valid
        with self._cond:
            if agent in self.agents and step == self._step:
                self._answers[agent] = action
                self._cond.notify_all()

    def wait_for_agents(self, timeout_s: float = 5.0) -> bool:
        """True once some subscriber matches the observation key (an agent is listening)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._publisher.matching_status.matching:
                return True
            time.sleep(0.01)
        return False

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        if step == 0:  # a new simulation: nothing held, nothing to hold from the one before
            self._last = {}
            self.timeouts = []
        with self._cond:
            self._step = step
            self._answers = {}
        payload = json.dumps({"step": step, "t": t, "obs": obs}, allow_nan=False)
        self._publisher.put(payload.encode())
        # nobody subscribed any more (the agent is gone): do not wait for it every step
        wait = self.timeout_s if self._publisher.matching_status.matching else 0.0
        deadline = time.monotonic() + wait
        with self._cond:
            while len(self._answers) < len(self.agents):
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
            answers = dict(self._answers)
            self._step = None
        actions: dict[str, Any] = {}
        for agent in self.agents:
            if agent in answers:
                actions[agent] = answers[agent]
            elif self.on_timeout == "abort":
                raise LockStepTimeout(agent, step, self.timeout_s, "on_timeout: abort")
            elif agent in self._last:
                actions[agent] = self._last[agent]
                self._held(step, agent)
            elif self.default_action is not None:
                actions[agent] = self.default_action
                self._held(step, agent)
            else:
                raise LockStepTimeout(
                    agent, step, self.timeout_s, "on_timeout: hold, but no action to hold yet"
                )
        self._last.update(actions)
        return actions

    def _held(self, step: int, agent: str) -> None:
        if not self.timeouts:
            self.warn(
                f"lock-step: agent {agent!r} sent no action for step {step} within "
                f"{self.timeout_s:g} s; holding its last action (on_timeout: hold)"
            )
        self.timeouts.append((step, agent))

    def close(self) -> None:
        for entity in (self._publisher, self._subscriber):
            with contextlib.suppress(Exception):  # the session may already be closed
                entity.undeclare()


class AgentClient:
    """An external controller for one agent: answers each observation with `policy(step, t,
    obs)` (None: no answer).

    With `run_id` it answers that run; with None every run on the router. With `make_policy`
    instead of `policy` each run gets a fresh policy, made again when a simulation starts
    (step 0), so a stateful planner never carries state from one simulation to the next.
    The policy runs on a Zenoh callback thread; keep it quick (it is the step's critical path).
    """

    def __init__(
        self,
        session: zenoh.Session,
        run_id: str | None,
        agent: str,
        policy: Policy | None = None,
        *,
        make_policy: Callable[[], Policy] | None = None,
    ) -> None:
        if (policy is None) == (make_policy is None):
            raise ValueError("give either policy or make_policy")
        self.session = session
        self.agent = zenoh_wire.check_run_id(agent)
        self.make_policy = make_policy
        self.policies: dict[str, Policy] = {}
        if policy is not None:
            self.policies[run_id or "*"] = policy
        self.steps: dict[str, int] = {}  # answered steps per run id
        self.errors: list[str] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        run = zenoh_wire.check_run_id(run_id) if run_id else "*"
        self._subscriber = session.declare_subscriber(obs_key(run), self._on_obs)

    @property
    def steps_answered(self) -> int:
        return sum(self.steps.values())

    def _policy(self, run_id: str, step: int) -> Policy:
        if self.make_policy is None:
            return self.policies.get(run_id) or self.policies["*"]
        if step == 0 or run_id not in self.policies:
            self.policies[run_id] = self.make_policy()  # a new simulation starts
        return self.policies[run_id]

    def _publisher(self, run_id: str) -> zenoh.Publisher:
        if run_id not in self._publishers:
            self._publishers[run_id] = self.session.declare_publisher(
                act_key(run_id, self.agent),
                encoding=zenoh.Encoding.APPLICATION_JSON,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
        return self._publishers[run_id]

    def _on_obs(self, sample: zenoh.Sample) -> None:
        run_id = str(sample.key_expr).split("/")[1]
        try:
            message = json.loads(sample.payload.to_bytes())
            step = message["step"]
            action = self._policy(run_id, step)(step, message["t"], message["obs"])
            if action is None:
                return  # the policy chose not to answer (tests use this to go silent)
            reply = json.dumps({"step": step, "action": action}, allow_nan=False)
            # counted before the answer leaves: the simulation may return from its step (and
            # a caller read `steps`) as soon as put() has delivered it
            self.steps[run_id] = self.steps.get(run_id, 0) + 1
            try:
                self._publisher(run_id).put(reply.encode())
            except Exception:
                self.steps[run_id] -= 1  # not sent after all
                raise
        except Exception as exc:  # a broken policy shows up as timeouts on the sim side
            self.errors.append(f"{run_id}: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        for entity in (self._subscriber, *self._publishers.values()):
            with contextlib.suppress(Exception):
                entity.undeclare()


class RemoteAgent:
    """The controller of a lock-step run: one agent answers every control step with an action
    that must fit the kind's `action_schema` (`sim.core.kind.LockStepSpec`); one that does not
    fails the run with the path of the offending field."""

    def __init__(self, session: zenoh.Session, run_id: str, spec: Any) -> None:
        self.agent = spec.agent
        self.wait_s = spec.wait_s
        self.lockstep = LockStepController(
            session,
            run_id,
            [self.agent],
            timeout_s=spec.timeout_s,
            on_timeout=spec.on_timeout,
            default_action=spec.default_action,
        )
        Draft202012Validator.check_schema(spec.action_schema)
        self._validator = Draft202012Validator(spec.action_schema)
        # the per-step check: jsonschema takes ~0.3-0.8 ms for the swarm's 8 wheel pairs, more
        # than the rest of the lock-step round trip; the compiled one ~10 us. jsonschema stays
        # the judge of a rejected action (its verdict and its message, as before)
        self._fast = jsonschema_rs.validator_for(spec.action_schema)

    def wait_for_agent(self) -> bool:
        return self.lockstep.wait_for_agents(self.wait_s)

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> Any:
        action = self.lockstep(step, t, obs)[self.agent]
        with contextlib.suppress(Exception):  # what it cannot take (a huge int), jsonschema does
            if self._fast.is_valid(action):
                return action
        error = best_match(self._validator.iter_errors(action))
        if error is not None:
            where = "/".join(str(p) for p in error.absolute_path) or "<action>"
            raise ValueError(
                f"lock-step agent {self.agent!r} answered step {step} with a bad action: "
                f"{where}: {error.message}"
            )
        return action

    @property
    def held(self) -> dict[str, int] | None:
        """Steps covered by `hold` (for result.json), None while the agent answered all."""
        t = self.lockstep.timeouts
        return {"held_steps": len(t), "first_held_step": t[0][0]} if t else None

    def close(self) -> None:
        self.lockstep.close()


def lockstep_for(config: Any, session: zenoh.Session | None, run_id: str) -> RemoteAgent | None:
    """The lock-step controller a scenario asks for (its `lockstep()` spec), else None.

    ValueError when it asks for one and there is no Zenoh session to run it on."""
    spec = config.lockstep()
    if spec is None:
        return None
    if session is None:
        raise ValueError("the scenario runs in lock step: the run needs --zenoh ENDPOINT")
    return RemoteAgent(session, run_id, spec)
