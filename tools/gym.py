"""Gymnasium environments for every kind with a lock-step spec: `cosim/<kind>-v0`.

    import gymnasium, tools.gym
    env = gymnasium.make("cosim/rover-v0", scenario="scenarios/rover_hills.yaml")
    env = gymnasium.make("tools.gym:cosim/rover-v0", overrides=["verify.max_time=4"])

Importing this module registers one environment per registry kind (built in or plug-in)
whose config gives a `LockStepSpec` with `controller.kind=zenoh`: the same contract as
lock-step over Zenoh (bridge/zenoh_cosim.py), in-process and without Zenoh.

How an episode runs: `reset()` starts the kind's `simulate()` in a worker thread with a
controller that hands each observation to the env and blocks on a queue for the action;
`step(action)` puts the action and waits for the next observation (or the end of the
simulation, with its summary). Exudyn's solve loop calls the controller from its pre-step
function, so the simulation keeps its own loop and the env only trades messages with it.
`close()`, a new `reset()` or Ctrl-C followed by `close()` makes the waiting controller raise
`EpisodeAborted` (a BaseException, which `sim.core.exudyn_solve` re-raises after the solver
stopped), so the thread ends and is joined; the thread is a daemon and a finaliser closes a
forgotten env, so nothing hangs the interpreter.

Spaces come from the kind's JSON Schemas (`space_of`); the optimisation runs once per
scenario and process (`tools.runner.first_solution`, cached) unless `solution=` gives one.
Reward, termination and truncation come from the kind (`Kind.reward()`). See docs/gym.md.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import weakref
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import gymnasium
import numpy as np
from gymnasium import spaces
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from sim.core import registry
from sim.core.frames import Frame
from sim.core.kind import Kind, LockStepSpec, Simulated
from sim.core.scenario import ScenarioError, dump_scenario, load_scenario, parse_scenario

if TYPE_CHECKING:
    from tools.gym_record import EpisodeRecorder

#: the controller the env's episodes force: the kinds then ask for a lock-step agent
LOCKSTEP = "controller.kind=zenoh"
#: integers without a bound in their schema get this one (Box needs finite integer bounds)
INT_BOUND = 2**31 - 1
#: s the env waits for a worker thread to end after aborting it
JOIN_S = 30.0


# -- spaces from JSON Schemas --------------------------------------------------------------
class Field:
    """One node of a schema as a Gymnasium space, with the conversions JSON <-> space value."""

    space: spaces.Space

    def encode(self, value: Any) -> Any:
        raise NotImplementedError

    def decode(self, value: Any, strict: bool = False) -> Any:
        """JSON from a space value or from JSON. `strict`: every property of the space, no
        other, numbers within bounds (ValueError, KeyError otherwise), so the result has the
        structure of the kind's own action and needs no schema check."""
        raise NotImplementedError


class Number(Field):
    """A number or integer: a Box of shape (), or (n,) / (n, m) for arrays of them."""

    def __init__(self, schema: dict[str, Any], shape: tuple[int, ...], integer: bool) -> None:
        self.integer = integer
        self.shape = shape
        self._has_bounds: bool | None = None
        dtype = np.int64 if integer else np.float64
        big = INT_BOUND if integer else np.inf
        low = max(_bound(schema, "minimum", "exclusiveMinimum", -big), -big)
        high = min(_bound(schema, "maximum", "exclusiveMaximum", big), big)
        self.space = spaces.Box(low=low, high=high, shape=shape, dtype=dtype)

    def encode(self, value: Any) -> np.ndarray:
        a = np.array(value, dtype=self.space.dtype)
        return a if a.shape == self.shape else a.reshape(self.shape)

    def decode(self, value: Any, strict: bool = False) -> Any:
        if isinstance(value, (bool, np.bool_)):
            raise TypeError(f"{value!r} is a boolean, not a number")
        if not self.shape and isinstance(value, np.ndarray) and value.ndim == 0:
            value = value.item()  # a value of a Box of shape (): a Python scalar
        if not self.shape and isinstance(value, (int, float, np.integer, np.floating)):
            x = int(value) if self.integer else float(value)  # a scalar in plain Python
            box = self.space
            if math.isfinite(x) and (not strict or float(box.low) <= x <= float(box.high)):
                return x
        if not self.integer and len(self.shape) == 1 and isinstance(value, (list, tuple)):
            # the common JSON case (wheel speeds) in plain Python: numpy costs ~10x here
            out = [float(v) for v in value]
            fine = len(out) == self.shape[0] and all(map(math.isfinite, out))
            if fine and not (strict and self._bounded()):
                return out
        a = np.asarray(value, dtype=self.space.dtype).reshape(self.shape)
        if not self.integer and not np.isfinite(a).all():
            raise ValueError(f"not a finite number: {a.tolist()}")
        if strict and self._bounded() and not self.space.contains(a):
            raise ValueError("out of bounds")
        return a.tolist()  # Python floats / ints, nested lists for arrays

    def _bounded(self) -> bool:
        if self._has_bounds is None:  # Columns sets its bounds after __init__
            box = self.space
            self._has_bounds = bool(np.isfinite(box.low).any() or np.isfinite(box.high).any())
        return self._has_bounds


class Enum(Field):
    def __init__(self, values: Sequence[Any]) -> None:
        self.values = list(values)
        self.space = spaces.Discrete(len(self.values))

    def encode(self, value: Any) -> np.int64:
        return np.int64(self.values.index(value))

    def decode(self, value: Any, strict: bool = False) -> Any:
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            return self.values[int(value)]
        return self.values[self.values.index(value)]  # the value itself (JSON actions)


class Object(Field):
    def __init__(self, fields: dict[str, Field]) -> None:
        self.fields = fields
        self.space = spaces.Dict({k: f.space for k, f in fields.items()})

    def encode(self, value: Any) -> dict[str, Any]:
        return {k: f.encode(value[k]) for k, f in self.fields.items()}

    def decode(self, value: Any, strict: bool = False) -> dict[str, Any]:
        if strict and (not isinstance(value, dict) or value.keys() != self.fields.keys()):
            raise KeyError("not the space's properties")
        return {k: f.decode(value[k], strict) for k, f in self.fields.items() if k in value}


class Sequence_(Field):
    """An array of objects (obstacles): a Tuple with the sample's length."""

    def __init__(self, items: list[Field]) -> None:
        self.items = items
        self.space = spaces.Tuple([f.space for f in items])

    def encode(self, value: Any) -> tuple[Any, ...]:
        return tuple(f.encode(v) for f, v in zip(self.items, value, strict=True))

    def decode(self, value: Any, strict: bool = False) -> list[Any]:
        return [f.decode(v, strict) for f, v in zip(self.items, value, strict=True)]


class Columns(Field):
    """An array of n objects of numbers (the rover's wheels, the obstacles), column-wise: a
    Dict of Boxes of shape (n, ...) by property, which is what learning code wants."""

    def __init__(self, n: int, fields: dict[str, Number]) -> None:
        self.n = n
        self.fields = {k: Number({}, (n, *f.shape), f.integer) for k, f in fields.items()}
        for k, f in fields.items():  # the items' bounds, repeated
            box = self.fields[k].space
            box.low[...] = f.space.low
            box.high[...] = f.space.high
        self.space = spaces.Dict({k: f.space for k, f in self.fields.items()})

    def encode(self, value: Any) -> dict[str, Any]:
        return {k: f.encode([v[k] for v in value]) for k, f in self.fields.items()}

    def decode(self, value: Any, strict: bool = False) -> list[dict[str, Any]]:
        if strict and value.keys() != self.fields.keys():
            raise KeyError("not the space's properties")
        cols = {k: f.decode(value[k], strict) for k, f in self.fields.items()}
        return [{k: c[i] for k, c in cols.items()} for i in range(self.n)]


def _columns(items: list[Field]) -> Columns | None:
    """Columns when the items are objects of the same numeric properties, else None."""
    first = items[0]
    if not isinstance(first, Object) or not first.fields:
        return None
    for f in items:
        if not isinstance(f, Object) or list(f.fields) != list(first.fields):
            return None
        if not all(isinstance(g, Number) for g in f.fields.values()):
            return None
        if any(g.shape != first.fields[k].shape for k, g in f.fields.items()):
            return None
    return Columns(len(items), dict(first.fields))  # type: ignore[arg-type]


def _bound(schema: dict[str, Any], inclusive: str, exclusive: str, default: float) -> float:
    if inclusive in schema:
        return float(schema[inclusive])
    return float(schema.get(exclusive, default))


def _numeric(schema: dict[str, Any]) -> str | None:
    t = schema.get("type")
    return t if t in ("number", "integer") else None


def space_of(schema: dict[str, Any], samples: Sequence[Any]) -> Field | None:
    """The field of a schema node, shaped by sample values (the first two observations, or
    the kind's own first action), or None where no space fits (strings, empty arrays, a
    shape that changes between the samples).

    - number / integer: Box between `minimum` and `maximum`; unbounded sides are +-inf
      (integers: +-INT_BOUND); `enum`: Discrete over its values, in the schema's order;
    - arrays of numbers (or of arrays of numbers): one Box, its shape the samples';
    - arrays of objects of numbers: a Dict of Boxes of shape (n, ...), n the samples' length
      (column-wise); other arrays of objects: a Tuple;
    - objects: a Dict of the properties (and `additionalProperties` keys, robots by id) that
      every sample has: what is there only sometimes (a planned path at step 0) stays out
      of the space, in `info["obs"]`.
    """
    if "enum" in schema:
        return Enum(schema["enum"])
    t = schema.get("type")
    if _numeric(schema):
        return Number(schema, (), t == "integer")
    if t == "array":
        items = schema.get("items", {})
        shapes = {np.asarray(v, dtype=object).shape for v in samples}
        if len(shapes) != 1:
            return None
        shape = shapes.pop()
        if _numeric(items) and len(shape) == 1:
            return Number(items, shape, items["type"] == "integer")
        inner = items.get("items", {})
        if items.get("type") == "array" and _numeric(inner) and len(shape) == 2 and shape[0]:
            return Number(inner, shape, inner["type"] == "integer")
        fields = [space_of(items, [v[i] for v in samples]) for i in range(len(samples[0]))]
        if not fields or any(f is None for f in fields):
            return None
        columns = _columns([f for f in fields if f is not None])
        return columns or Sequence_([f for f in fields if f is not None])
    if t == "object" and all(isinstance(v, dict) for v in samples):
        props = schema.get("properties", {})
        extra = schema.get("additionalProperties")
        out: dict[str, Field] = {}
        for k in samples[0]:
            if not all(k in v for v in samples):
                continue
            sub = props.get(k, extra if isinstance(extra, dict) else None)
            if sub is not None and (f := space_of(sub, [v[k] for v in samples])) is not None:
                out[k] = f
        return Object(out) if out else None
    return None


# -- the episode in a worker thread --------------------------------------------------------
class EpisodeAborted(BaseException):
    """Raised in the simulation's controller when the env stops the episode (close, reset):
    a BaseException, so no `except Exception` in a kind swallows it."""


_ABORT = object()


class _Handoff:
    """The controller a kind's simulation calls: puts each observation on `obs`, waits on
    `act`. `held` is what lock-step controllers report (nothing is ever held here)."""

    held = None

    def __init__(self) -> None:
        # SimpleQueue: half the cost of a Queue's hand-over (~15 us a round trip)
        self.obs: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
        self.act: queue.SimpleQueue[Any] = queue.SimpleQueue()

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> Any:
        self.obs.put(("obs", obs))
        action = self.act.get()
        if action is _ABORT:
            raise EpisodeAborted
        return action


class Episode:
    """One simulation of the kind in a daemon thread, traded with message by message."""

    def __init__(
        self, kind: Kind, solution: dict[str, Any], record: Callable[[Frame], None] | None = None
    ) -> None:
        self.handoff = _Handoff()
        self.state: dict[str, Any] | None = None
        self.done = False
        topic = kind.state_topic

        def emit(frame: Frame) -> None:
            if frame.topic == topic:
                self.state = frame.data
            if record is not None:
                record(frame)

        def run() -> None:
            try:
                sim = kind.simulate(solution, 0, 0.0, emit, self.handoff)
                self.handoff.obs.put(("end", sim))
            except EpisodeAborted:
                self.handoff.obs.put(("aborted", None))
            except BaseException as exc:  # handed to the env's thread, raised there
                self.handoff.obs.put(("error", exc))

        self.thread = threading.Thread(target=run, name="cosim-gym-episode", daemon=True)
        self.thread.start()

    def next(self, action: Any = _ABORT) -> tuple[str, Any]:
        """Send `action` (none at the start) and wait for the next observation or the end."""
        if action is not _ABORT:
            self.handoff.act.put(action)
        what, value = self.handoff.obs.get()
        if what != "obs":
            self.done = True
            self.thread.join(JOIN_S)
        if what == "error":
            raise value
        return what, value

    def close(self) -> None:
        """Abort the simulation if it still runs, and wait for its thread."""
        if self.thread.is_alive():
            self.handoff.act.put(_ABORT)
            self.thread.join(JOIN_S)
        self.done = True


# -- the environment -----------------------------------------------------------------------
@cache
def _cached_solution(kind: str, text: str) -> str:
    """The first solution a run of this resolved scenario simulates (JSON, so callers get a
    fresh copy): the optimisation once per scenario and process."""
    from tools.runner import first_solution

    config = parse_scenario(text, f"<{kind} scenario>")
    return json.dumps(first_solution(config, registry.kind_class(kind)(config)))


def _solution_from(given: dict[str, Any] | str | Path) -> dict[str, Any]:
    """A solution dict, or the first simulated solution of a run folder / its result.json."""
    if isinstance(given, dict):
        return given
    path = Path(given)
    result = json.loads((path / "result.json" if path.is_dir() else path).read_text())
    simulated = [s for s in result["solutions"] if s.get("verification")]
    if not simulated:
        raise ValueError(f"{path}: no simulated solution to start from")
    return min(simulated, key=lambda s: s["verification"].get("t_start", 0.0))


def _override(key: str, value: Any) -> str:
    """`a.b=v` from a keyword (`a__b` also names `a.b`) and a Python value (as YAML/JSON)."""
    return f"{key.replace('__', '.')}={json.dumps(value)}"


class CosimEnv(gymnasium.Env):
    """A lock-step kind as a Gymnasium environment (see the module docstring).

    `scenario`: a scenario file (default: the kind's example); `overrides`: `--set` style
    "a.b=value" strings, and any other keyword `a__b=value` / `**{"a.b": value}` one more;
    `solution`: the solution to simulate (a dict as in result.json, or a run folder or its
    result.json); by default the scenario's optimisation runs once per process and its first
    simulated solution is used. The observation and action spaces are Dicts from the kind's
    lock-step JSON Schemas; `step()` also takes the action as plain JSON (the kind's own
    controller's answer). `info["obs"]` is the observation as JSON (with what the space leaves
    out: strings, step-0 extras such as a planned path), `info["state"]` the kind's latest
    state record, and at the end `info["summary"]` the run's summary. `record`: a folder in
    which each episode becomes a run folder (`tools.gym_record`; `record_rerun=False`: no
    .rrd), named at the end in `info["run_dir"]`. `info_json=False` leaves `obs` and `state`
    out of `info` (less for vectorised envs to pickle and merge)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        kind: str,
        scenario: str | Path | None = None,
        overrides: Sequence[str] = (),
        solution: dict[str, Any] | str | Path | None = None,
        record: str | Path | None = None,
        record_rerun: bool = True,
        info_json: bool = True,
        render_mode: str | None = None,
        **more: Any,
    ) -> None:
        self.kind_name = kind
        sets = [*overrides, *(_override(k, v) for k, v in more.items()), LOCKSTEP]
        self.config = _config(kind, scenario, sets)
        spec = self.config.lockstep()
        if spec is None:
            raise ValueError(f"kind {kind!r} has no lock-step spec: it is no environment")
        self.spec_lockstep: LockStepSpec = spec
        self.kind: Kind = registry.kind_class(kind)(self.config)
        if solution is None:
            solution = json.loads(_cached_solution(kind, dump_scenario(self.config)))
        self.solution = _solution_from(solution)
        self.render_mode = render_mode
        self.info_json = info_json
        self._validator = Draft202012Validator(spec.action_schema)
        self._episode: Episode | None = None
        # a forgotten env's episode is aborted when the env is collected, or at exit
        self._episode_box: list[Episode | None] = [None]
        weakref.finalize(self, _close_episode, self._episode_box)
        self._recorder: EpisodeRecorder | None = None
        self._spaces()  # a probe episode, not recorded
        if record is not None:
            from tools.gym_record import EpisodeRecorder

            self._recorder = EpisodeRecorder(record, self.config, self.solution, record_rerun)

    # the spaces need the shapes the schemas leave open: the first observation gives them
    def _spaces(self) -> None:
        """Shapes the schemas leave open (robot ids, obstacles) from a probe episode: its
        first two observations, the kind's own first action (else the default action)."""
        obs = [self._start()]
        policy = self.kind.agent_policy()
        sample = policy(0, float(obs[0].get("t", 0.0)), obs[0]) if policy else None
        if sample is None:
            sample = self.spec_lockstep.default_action
        if sample is None:
            raise ValueError(
                f"kind {self.kind_name!r} has neither a built-in controller nor a default "
                "action: the action space's open shapes cannot be fixed"
            )
        assert self._episode is not None
        what, value = self._episode.next(sample)
        if what == "obs":
            obs.append(value)
        self._stop()
        o = space_of(self.spec_lockstep.observation_schema, obs)
        a = space_of(self.spec_lockstep.action_schema, [sample])
        assert isinstance(o, Object) and isinstance(a, Object)
        self._obs_field, self._act_field = o, a
        self.observation_space = o.space
        self.action_space = a.space

    def _start(self) -> dict[str, Any]:
        self._stop()
        # a fresh kind per episode (17 ms for a rover, < 1 ms for the others): nothing a
        # simulation leaves in it (tracks kept for pictures) carries over or piles up
        self.kind = registry.kind_class(self.kind_name)(self.config)
        recorder = self._recorder
        if recorder is not None:
            recorder.start(self.kind)
        self._episode = Episode(
            self.kind, self.solution, recorder.write if recorder is not None else None
        )
        self._episode_box[0] = self._episode
        what, value = self._episode.next()
        if what != "obs":
            raise RuntimeError(f"kind {self.kind_name!r}: the simulation ended before step 0")
        return value

    def _stop(self) -> None:
        if self._episode is not None:
            self._episode.close()
            self._episode = self._episode_box[0] = None
        if self._recorder is not None:
            self._recorder.abort()  # an episode cut short stays .partial

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """A new episode from the start. The physics is deterministic: `seed` seeds only
        `np_random` (and so the spaces' samples); vary the scenario (its `seed`, say) with
        `overrides` for other episodes."""
        super().reset(seed=seed)
        obs = self._start()
        self._reward = self.kind.reward()
        self._reward.reset(obs)
        self._obs, self._steps, self._return = obs, 0, 0.0
        info = {"obs": obs, "state": None, "step": 0} if self.info_json else {"step": 0}
        return self._obs_field.encode(obs), info

    def action_json(self, action: Any) -> Any:
        """The action as the kind takes it: JSON that fits the kind's action schema, else
        ValueError naming the offending field. An action with every property of the space
        (any value of it) has the kind's own action's structure: no schema check needed
        (it costs ~100 us a step); anything else is checked against the schema."""
        try:
            return self._act_field.decode(action, strict=True)
        except (ValueError, KeyError, TypeError, IndexError, AttributeError):
            pass
        failure = None
        try:
            out = self._act_field.decode(action)
        except (ValueError, KeyError, TypeError, IndexError, AttributeError) as exc:
            out, failure = _plain(action), f"{type(exc).__name__}: {exc}"
        error = best_match(self._validator.iter_errors(out))
        if error is not None:
            where = "/".join(str(p) for p in error.absolute_path) or "<action>"
            failure = f"{where}: {error.message}"
        if failure is not None:
            raise ValueError(f"cosim/{self.kind_name}-v0: bad action: {failure}")
        return out

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._episode is None or self._episode.done:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        act = self.action_json(action)  # a bad action: nothing sent, the episode goes on
        try:
            return self._step(act)
        except BaseException:
            # Ctrl-C (or the kind's error) once the action is sent: the simulation and the
            # env may be a step apart, so this episode takes no more (reset() or close())
            self._episode.done = True
            raise

    def _step(self, act: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        assert self._episode is not None
        what, value = self._episode.next(act)
        self._steps += 1
        state = self._episode.state
        info: dict[str, Any] = {"step": self._steps}
        if self.info_json:
            info["state"] = state
        if what == "obs":
            self._obs = value
            reward = float(self._reward.step(value, act, state))
            self._return += reward
            if self.info_json:
                info["obs"] = value
            return self._obs_field.encode(value), reward, False, False, info
        assert isinstance(value, Simulated)
        reward, terminated = self._reward.end(value.summary)
        self._return += reward
        info |= {"summary": value.summary, "duration": value.duration}
        if self.info_json:
            info["obs"] = self._obs
        if self._recorder is not None:
            episode = {"steps": self._steps, "return": self._return}
            episode |= {"terminated": bool(terminated), "truncated": not terminated}
            info["run_dir"] = str(self._recorder.finish(value, episode))
        return (
            self._obs_field.encode(self._obs),  # the simulation ends without a new one
            float(reward),
            bool(terminated),
            not terminated,
            info,
        )

    def close(self) -> None:
        self._stop()
        super().close()


def _plain(value: Any) -> Any:
    """numpy arrays and scalars as lists and numbers (for the schema check's message)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value.tolist() if isinstance(value, (np.ndarray, np.generic)) else value


def _close_episode(box: list[Episode | None]) -> None:
    if box[0] is not None:
        box[0].close()


def _config(kind: str, scenario: str | Path | None, sets: list[str]) -> Any:
    """The scenario (default: the kind's example) with the overrides; ValueError naming the
    file, line and field when it is not valid for the kind."""
    try:
        if scenario is not None:
            config = load_scenario(scenario, sets)
        else:
            example = _example(kind)
            if example is None:
                raise ValueError(f"kind {kind!r} has no example scenario: give scenario=")
            config = parse_scenario(example[0], example[1], sets)
    except ScenarioError as exc:
        raise ValueError(str(exc)) from None
    if config.kind != kind:
        raise ValueError(f"{scenario}: a {config.kind!r} scenario, not {kind!r}")
    return config


def _example(kind: str) -> tuple[str, str] | None:
    from tools.kind_check import example_text

    return example_text(registry.spec(kind))


def has_lockstep(kind: str) -> bool:
    """True if the kind's example, driven by an outside controller, asks for lock-step."""
    try:
        example = _example(kind)
        if example is None:
            return False
        config = parse_scenario(example[0], example[1], [*registry.spec(kind).smoke, LOCKSTEP])
    except (ScenarioError, OSError, KeyError, TypeError, ImportError):
        return False  # no `controller` section, no example: never driven from outside
    return config.lockstep() is not None


def env_id(kind: str) -> str:
    return f"cosim/{kind}-v0"


def register_all(kinds: Callable[[], list[str]] = registry.names) -> list[str]:
    """Register `cosim/<kind>-v0` for every kind with a lock-step spec; their ids."""
    ids = []
    for kind in kinds():
        if has_lockstep(kind):
            gymnasium.register(
                id=env_id(kind), entry_point="tools.gym:CosimEnv", kwargs={"kind": kind}
            )
            ids.append(env_id(kind))
    return ids


ENV_IDS = register_all()
