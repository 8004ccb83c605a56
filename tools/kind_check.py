"""A checker for scenario kinds, like Gymnasium's `env_checker`: tells a kind author what their
kind gets wrong against the contract in `sim.core.kind`, from the registry entry to a whole
recorded run (`cosim check KIND`).

Each check that fails adds a line saying what is wrong and where; later checks that need an
earlier one are skipped. The run checks use the kind's example scenario (or the one given)
with the spec's `smoke` overrides, so they take seconds. In the runs, every `simulate()` is
watched: what it emits and returns must be JSON, inside its time span, and never both.
"""

from __future__ import annotations

import importlib.util
import json
import math
import tempfile
import traceback
import typing
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from sim.core import registry
from sim.core.config import CostItem, ScenarioBase
from sim.core.frames import Frame, seconds_to_ns
from sim.core.kind import Kind, LockStepSpec, Simulated, Table, Views
from sim.core.problem import Evaluation, Problem
from sim.core.scenario import ScenarioError

if typing.TYPE_CHECKING:
    from tools.runner import RunOptions, RunOutcome


@dataclass
class CheckReport:
    kind: str
    passed: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    #: not wrong, but probably not meant (a cost item the server does not know)
    warnings: list[str] = field(default_factory=list)
    #: the whole trace of each exception a check met (`cosim check --traceback`)
    traces: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


class _Failed(Exception):
    pass


@dataclass
class WatchedRun:
    """A recorded run made with every `simulate()` watched (`watched_run`). `check_kind` can
    check it in place of a run of its own, so a test suite that records a kind's example
    anyway checks the contract on that one run."""

    config: ScenarioBase
    outcome: RunOutcome | None
    #: the `simulate()` calls that returned
    calls: int
    #: what stopped the run: the watch's finding or the kind's own exception
    error: Exception | None = None


def watched_run(config: ScenarioBase, options: RunOptions) -> WatchedRun:
    """`run_config(config, options)` with every `simulate()` watched as `cosim check` does,
    but for the frames' schemas: `check_kind` fits every recorded frame to its schema after
    the run, and that check is most of a watched run's cost (jsonschema). A failure is kept
    in the answer (`error`), not raised."""
    import dataclasses

    from tools.runner import run_config

    kind = registry.kind_class(config.kind)(config)
    watched = _Watched(kind, schemas=False)
    try:
        outcome = run_config(config, dataclasses.replace(options, kind=kind))
    except Exception as exc:
        return WatchedRun(config, None, watched.calls, exc)
    return WatchedRun(config, outcome, watched.calls)


def example_text(spec: registry.KindSpec) -> tuple[str, str] | None:
    """(text, where) of a kind's example scenario: packaged ("package:file.yaml"), or a path
    in cosim's own source tree ("scenarios/x.yaml", there in a checkout)."""
    if not spec.example:
        return None
    if ":" in spec.example:
        package, _, name = spec.example.partition(":")
        return (resources.files(package) / name).read_text(encoding="utf-8"), spec.example
    path = Path(registry.__file__).resolve().parents[2] / spec.example
    return (path.read_text(encoding="utf-8"), str(path)) if path.is_file() else None


def check_kind(
    name: str,
    scenario: Path | None = None,
    run: bool = True,
    twice: bool = True,
    recorded: WatchedRun | None = None,
) -> CheckReport:
    """Check kind `name`; with `run`, also a recorded run, and with `twice` its determinism
    and its replay (a second run from the scenario the recording carries).

    The packaged example is checked even when `scenario` is given (users start from it).
    `recorded`: a run of this kind already made by `watched_run`, checked in place of a new
    run of the scenario (the test suite shares its runs so)."""
    report = CheckReport(name)
    roots: list[Path] = []

    def check(what: str, fn: Callable[[], Any], fatal: bool = True) -> Any:
        try:
            value = fn()
        except _Failed as exc:
            report.problems.append(f"{what}: {exc}")
            if fatal:
                raise
            return None
        except ScenarioError as exc:  # bad input: located in the file already
            report.problems.append(f"{what}: {'; '.join(str(i) for i in exc.issues)}")
            if fatal:
                raise _Failed(str(exc)) from None
            return None
        except Exception as exc:
            lines = str(exc).strip().splitlines() or [""]
            text = lines[0] + (" ..." if len(lines) > 1 else "")
            report.problems.append(f"{what}: {type(exc).__name__}: {text}{_where(exc, roots)}")
            report.traces.append("".join(traceback.format_exception(exc)))
            if fatal:
                raise _Failed(str(exc)) from None
            return None
        report.passed.append(what)
        return value

    try:
        spec = check("registry entry", lambda: _spec(name))
        roots.extend(_package_dirs(spec))
        config_cls = check("config class", lambda: _config_class(spec))
        if scenario is None:
            text, file = check("example scenario", lambda: _example(spec))
            config = check(f"{file} validates", lambda: _parse(text, file, spec.smoke, config_cls))
        else:
            if spec.example:
                check(f"example {spec.example} validates", lambda: _example_ok(spec), fatal=False)
            text, file = scenario.read_text(encoding="utf-8"), str(scenario)
            config = check(f"{file} validates", lambda: _parse(text, file, spec.smoke, config_cls))
        unknown = check("cost()", lambda: _cost(config))
        if unknown:
            known = ", ".join(_known_costs())
            report.warnings.append(
                f"cost(): {', '.join(map(repr, unknown))} is not a name the server caps, so "
                f"nothing limits it (known: {known})"
            )
        check("lockstep()", lambda: _lockstep(config))
        kind = check("kind class", lambda: _kind(spec, config))
        check("problem", lambda: _problem(kind.problem, config.seed))
        check("views() and static_frames()", lambda: _frames(kind))
        if run:
            what = "a recorded run, twice, and its replay" if twice else "a recorded run"
            check(what, lambda: _runs(config, spec, twice, recorded))
    except _Failed:
        pass
    return report


def _package_dirs(spec: registry.KindSpec) -> list[Path]:
    """The folders of the kind's own code (where a user exception is located)."""
    dirs = []
    for ref in (spec.config, spec.kind):
        module = ref.partition(":")[0]
        package = module.rpartition(".")[0] or module
        try:
            found = importlib.util.find_spec(package)
        except (ImportError, ValueError):
            continue
        if found is not None and found.submodule_search_locations:
            dirs += [Path(p).resolve() for p in found.submodule_search_locations]
        elif found is not None and found.origin:
            dirs.append(Path(found.origin).resolve())
    return dirs


def _where(exc: BaseException, roots: list[Path]) -> str:
    """ " at pkg/file.py:57 in fn" for the innermost line of the kind's own code that the
    exception passed through (else its innermost line), with a pointer to the whole trace."""
    entries = traceback.extract_tb(exc.__traceback__)
    if not entries:
        return ""

    def mine(entry: traceback.FrameSummary) -> Path | None:
        path = Path(entry.filename).resolve()
        for root in roots:
            if path == root or root in path.parents:
                return path.relative_to(root.parent)
        return None

    for entry in reversed(entries):
        rel = mine(entry)
        if rel is not None:
            return f" at {rel}:{entry.lineno} in {entry.name} (--traceback for the whole trace)"
    entry = entries[-1]
    return f" at {entry.filename}:{entry.lineno} in {entry.name} (--traceback for the whole trace)"


def _spec(name: str) -> registry.KindSpec:
    if not registry.is_kind(name):
        raise _Failed(registry.unknown_kind_message(name))
    return registry.spec(name)


def _config_class(spec: registry.KindSpec) -> type:
    cls = registry.load(spec.config)
    if not (isinstance(cls, type) and issubclass(cls, ScenarioBase)):
        raise _Failed(f"{spec.config} must be a subclass of sim.core.config.ScenarioBase")
    kind_field = cls.model_fields["kind"].annotation
    if typing.get_args(kind_field) != (spec.name,):
        raise _Failed(f'{spec.config}.kind must be declared Literal["{spec.name}"]')
    return cls


def _example(spec: registry.KindSpec) -> tuple[str, str]:
    if not spec.example:
        raise _Failed("the KindSpec has no example: give one with --scenario FILE")
    try:
        found = example_text(spec)
    except (FileNotFoundError, ModuleNotFoundError) as exc:
        raise _Failed(
            f"{spec.example}: {exc.strerror or exc} (is the YAML file package data of the "
            "installed package? see [tool.setuptools.package-data])"
        ) from None
    if found is None:
        raise _Failed(f"{spec.example}: no such file")
    return found


def _example_ok(spec: registry.KindSpec) -> None:
    text, file = _example(spec)
    _parse(text, file, spec.smoke, registry.config_class(spec.name))


def _parse(text: str, file: str, smoke: tuple[str, ...], cls: type) -> ScenarioBase:
    from sim.core.scenario import parse_scenario

    config = parse_scenario(text, file, list(smoke))
    if not isinstance(config, cls):
        raise _Failed(f"the scenario's kind is {config.kind!r}, not this kind")
    return config


def _known_costs() -> list[str]:
    from tools.admission import Caps

    return list(Caps().limits())


def _cost(config: ScenarioBase) -> list[str]:
    """The cost items' names the server does not cap (a typo is silently unlimited)."""
    items = config.cost()
    for item in items:
        if not isinstance(item, CostItem) or not math.isfinite(float(item.value)):
            raise _Failed(f"cost() must return CostItems with finite values, got {item!r}")
    known = set(_known_costs())
    return [item.name for item in items if item.name not in known]


def _lockstep(config: ScenarioBase) -> None:
    spec = config.lockstep()
    if spec is None:
        return
    if not isinstance(spec, LockStepSpec):
        raise _Failed("lockstep() must return a sim.core.kind.LockStepSpec or None")
    meta = Draft202012Validator(Draft202012Validator.META_SCHEMA)
    for which in ("observation_schema", "action_schema"):
        error = best_match(meta.iter_errors(getattr(spec, which)))
        if error is not None:
            where = "/".join(str(p) for p in error.absolute_path) or "the top level"
            raise _Failed(
                f"{which} is not a JSON Schema (draft 2020-12): at {where}: {_short(error.message)}"
            )


def _short(text: str, limit: int = 120) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _json_error(value: Any, where: str) -> str | None:
    """None if `value` is plain JSON (no NaN, no infinity), else "where.key.path: why"."""
    try:
        json.dumps(value, allow_nan=False)
        return None
    except (TypeError, ValueError):
        pass

    def walk(v: Any, path: str) -> str | None:
        if isinstance(v, dict):
            for k, item in v.items():
                if not isinstance(k, str | int | float | bool) and k is not None:
                    return f"{path}: key {k!r} ({_type(k)}) is not a JSON key"
                found = walk(item, f"{path}.{k}")
                if found:
                    return found
            return None
        if isinstance(v, list | tuple):
            for i, item in enumerate(v):
                found = walk(item, f"{path}[{i}]")
                if found:
                    return found
            return None
        if isinstance(v, float) and not math.isfinite(v):
            return f"{path}: {v} is not allowed in JSON"
        if v is None or isinstance(v, str | int | float | bool):
            return None
        hint = " (use bool(), int(), float() or .tolist())" if _type(v).startswith("numpy") else ""
        return f"{path}: {_type(v)} is not JSON serializable{hint}"

    return walk(value, where) or f"{where}: not JSON serializable"


def _type(v: Any) -> str:
    t = type(v)
    return t.__name__ if t.__module__ == "builtins" else f"{t.__module__}.{t.__name__}"


def _kind(spec: registry.KindSpec, config: ScenarioBase) -> Kind:
    cls = registry.load(spec.kind)
    if not (isinstance(cls, type) and issubclass(cls, Kind)):
        raise _Failed(f"{spec.kind} must be a subclass of sim.core.kind.Kind")
    kind = cls(config)
    if not kind.state_topic.startswith("/") or kind.state_topic.startswith("/optim/"):
        raise _Failed(f"state_topic {kind.state_topic!r} must be '/<kind>/state'")
    return kind


#: keys the runner sets in each solution beside what `decode()` returns
RESERVED = frozenset(
    {
        "objectives",
        "feasible",
        "stage",
        "verification",
        "seed_solution",
        "improved",
        "solver",
        "optimised",
    }
)


def population(problem: Problem, rng: np.random.Generator, n: int = 8) -> np.ndarray:
    """A random population in the problem's decision space."""
    if problem.k_ones or problem.ones_range:
        lo, hi = problem.ones_range or (problem.k_ones, problem.k_ones)
        X = np.zeros((n, problem.n_var), bool)
        for row in X:
            row[rng.choice(problem.n_var, int(rng.integers(lo, hi + 1)), replace=False)] = True
        return X
    if problem.xl is None or problem.xu is None:
        raise _Failed("a real-valued problem needs bounds xl and xu")
    return rng.uniform(problem.xl, problem.xu, size=(n, problem.n_var))


def _problem(problem: Problem | None, seed: int) -> None:
    if problem is None:
        return
    if not isinstance(problem, Problem):
        raise _Failed("problem must be a sim.core.problem.Problem or None")
    if not problem.objectives:
        raise _Failed("a Problem needs at least one objective")
    X = population(problem, np.random.default_rng(seed))
    ev = problem.evaluate(X)
    if not isinstance(ev, Evaluation):
        raise _Failed("evaluate() must return a sim.core.problem.Evaluation")
    if ev.F.shape != (len(X), len(problem.objectives)):
        raise _Failed(
            f"evaluate(): F has shape {ev.F.shape}, expected {(len(X), len(problem.objectives))}"
        )
    if ev.G.shape != (len(X), len(problem.constraints)):
        raise _Failed(
            f"evaluate(): G has shape {ev.G.shape}, expected {(len(X), len(problem.constraints))}"
        )
    if not (np.all(np.isfinite(ev.F)) and np.all(np.isfinite(ev.G))):
        raise _Failed("evaluate() returned NaN or infinite values")
    again = problem.evaluate(X.copy())
    if not (np.array_equal(ev.F, again.F) and np.array_equal(ev.G, again.G)):
        raise _Failed("evaluate() is not deterministic: the same population gave other values")
    decoded = problem.decode(X[0])
    if not isinstance(decoded, dict):
        raise _Failed(f"decode() must return a dict, got {type(decoded).__name__}")
    error = _json_error(decoded, "decode()")
    if error:
        raise _Failed(error)
    taken = sorted(set(decoded) & RESERVED)
    if taken:
        raise _Failed(
            f"decode() returns {', '.join(map(repr, taken))}, a key the runner sets in each "
            "solution beside decode()'s (objectives, feasible, stage, verification, ...): "
            "rename it"
        )


def _frames(kind: Kind) -> None:
    from bridge import schemas

    if not isinstance(kind.views(), Views):
        raise _Failed("views() must return a sim.core.kind.Views")
    schemas.validate("cosim.Views", kind.views().to_json())
    for frame in kind.static_frames():
        _frame_ok(frame, "static_frames()")
    _announced(kind, kind.static_frames(), "static_frames()")


def _announced(kind: Kind, frames: list[Frame], where: str) -> None:
    """Every frame's topic is among `kind.topics()` with its schema: live viewers announce
    those before the run, and a topic first advertised mid-run can be lost to a client."""
    topics = kind.topics()
    for f in frames:
        if topics.get(f.topic) == f.schema:
            continue
        if f.topic == kind.state_topic and kind.state_schema is None:
            fix = f'set state_schema = "{f.schema}" in the kind class'
        else:
            fix = f'add "{f.topic}": "{f.schema}" to topics() (super().topics() | {{...}})'
        said = f" (topics() says {topics[f.topic]})" if f.topic in topics else ""
        raise _Failed(f"{where}: {f.topic} ({f.schema}) is not announced{said}: {fix}")


def _frame_ok(frame: Any, where: str, schema: bool = True) -> None:
    from bridge import schemas

    if not isinstance(frame, Frame):
        raise _Failed(
            f"{where} must give sim.core.frames.Frame objects, got {type(frame).__name__}"
        )
    error = _json_error(frame.data, f"{frame.topic} at {frame.log_time_ns} ns: data")
    if error:
        raise _Failed(f"{where}: {error}")
    if not schema:
        return
    # every frame against its schema: Foxglove's, cosim's, or the kind's own file (a kind
    # that ships none gets the permissive object schema, which any JSON object fits)
    errors = schemas.errors(frame.schema, frame.data)
    if errors:
        whose = "Foxglove's schema" if frame.schema.startswith("foxglove.") else "its schema"
        raise _Failed(f"{where}: {frame.schema} on {frame.topic} breaks {whose}: {errors[0]}")


class _Watched:
    """A kind's `simulate`, watched in a run: each call's emitted and returned frames must be
    plain JSON, stamped within [t0, t0 + duration] with the state starting at t0, and never
    both emitted and returned (the runner records both)."""

    def __init__(self, kind: Kind, schemas: bool = True) -> None:
        self.kind, self.inner, self.calls, self.schemas = kind, kind.simulate, 0, schemas
        kind.simulate = self  # type: ignore[method-assign]

    def __call__(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
        controller: Any = None,
    ) -> Any:
        emitted: list[Frame] = []

        def tap(frame: Frame) -> None:
            _frame_ok(frame, f"simulation {index}: emit()", self.schemas)
            emitted.append(frame)
            if emit is not None:
                emit(frame)

        sim = self.inner(solution, index, t0, tap, controller)
        self.calls += 1
        where = f"simulation {index}"
        if not isinstance(sim, Simulated):
            raise _Failed(f"{where}: simulate() must return sim.core.kind.Simulated")
        if not isinstance(sim.summary, dict):
            raise _Failed(f"{where}: Simulated.summary must be a dict")
        error = _json_error(sim.summary, "summary")
        if error:
            raise _Failed(f"{where}: {error}")
        if not (isinstance(sim.duration, int | float) and math.isfinite(sim.duration)):
            raise _Failed(f"{where}: Simulated.duration must be a finite number of seconds")
        if sim.duration < 0:
            raise _Failed(f"{where}: Simulated.duration is negative ({sim.duration:g} s)")
        for frame in sim.frames:
            _frame_ok(frame, f"{where}: Simulated.frames", self.schemas)
        _both(emitted, list(sim.frames), where)
        _span(emitted + list(sim.frames), t0, float(sim.duration), self.kind.state_topic, where)
        _announced(self.kind, emitted + list(sim.frames), where)
        return sim


def _both(emitted: list[Frame], returned: list[Frame], where: str) -> None:
    seen = {(f.topic, f.log_time_ns): f for f in emitted}
    ids = {id(f) for f in emitted}
    twice = [f for f in returned if id(f) in ids or seen.get((f.topic, f.log_time_ns)) == f]
    if twice:
        f = twice[0]
        raise _Failed(
            f"{where}: {len(twice)} frames were both emitted and returned, so each is recorded "
            f"twice (first: {f.topic} at {f.log_time_ns} ns); return only frames not emitted"
        )


def _span(frames: list[Frame], t0: float, duration: float, state_topic: str, where: str) -> None:
    lo, hi = seconds_to_ns(t0), seconds_to_ns(t0 + duration)
    late = "; a pre-step function's t is its step's end: the state it reads is from t - h"
    for f in frames:
        if f.timeline != "sim_time":
            continue
        if f.log_time_ns < lo or f.log_time_ns > hi:
            dt = (f.log_time_ns - lo) / 1e9
            raise _Failed(
                f"{where}: a {f.topic} frame at t0 {dt:+.6g} s lies outside the simulation's "
                f"span [t0, t0 + duration] = [t0, t0 + {duration:.6g} s] (stamps are "
                f"seconds_to_ns(t0 + t); Simulated.duration is in s){late if dt > 0 else ''}"
            )
    stamps = [f.log_time_ns for f in frames if f.topic == state_topic]
    if len(set(stamps)) < len(stamps):
        twice = min(ns for ns, n in Counter(stamps).items() if n > 1)
        raise _Failed(
            f"{where}: two {state_topic} frames at t0 + {(twice - lo) / 1e9:.6g} s: one state "
            f"per stamp{late}"
        )
    if stamps and min(stamps) != lo:
        dt = (min(stamps) - lo) / 1e9
        raise _Failed(
            f"{where}: the first {state_topic} frame is at t0 + {dt:.6g} s, not at t0: the "
            f"state starts at t0{late}"
        )


def _runs(
    config: ScenarioBase,
    spec: registry.KindSpec,
    twice: bool = True,
    recorded: WatchedRun | None = None,
) -> None:
    from bridge.mcap_read import read_attachment, read_frames
    from bridge.replay import frames_equal
    from sim.core.scenario import parse_scenario
    from tools.runner import RunOptions, run_config

    with tempfile.TemporaryDirectory() as tmp:
        if recorded is None:
            kind = registry.load(spec.kind)(config)
            watched = _Watched(kind)
            first = run_config(config, RunOptions(out=Path(tmp) / "a", kind=kind))
            calls = watched.calls
        else:
            if recorded.config.kind != spec.name:
                raise _Failed(f"the run given is of kind {recorded.config.kind!r}, not this kind")
            if recorded.error is not None or recorded.outcome is None:
                raise recorded.error or _Failed("the run given has no outcome")
            first, calls = recorded.outcome, recorded.calls
            kind = first.kind
        frames = list(read_frames(first.run_dir / "recording.mcap"))
        topics = {f.topic for f in frames}
        if calls and kind.state_topic not in topics:
            raise _Failed(f"the run recorded nothing on the state topic {kind.state_topic}")
        for frame in frames:
            _frame_ok(frame, "the recorded run")
        if twice:
            # as `cosim replay --verify` does: again from the scenario the recording carries
            text = read_attachment(first.run_dir / "recording.mcap", "scenario.yaml").decode()
            again = parse_scenario(text, "recording.mcap:scenario.yaml")
            second = run_config(again, RunOptions(out=Path(tmp) / "b", rerun=False, plots=False))
            a = {k: v for k, v in first.result.items() if k != "timing"}
            b = {k: v for k, v in second.result.items() if k != "timing"}
            if json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
                raise _Failed("two runs with the same scenario and seed gave different result.json")
            diff = frames_equal(frames, read_frames(second.run_dir / "recording.mcap"))
            if diff is not None:
                raise _Failed(f"two runs with the same seed recorded different frames: {diff}")
        for table in kind.summary(first.result):
            if not isinstance(table, Table):
                raise _Failed("summary() must return sim.core.kind.Table objects")
        if not (first.run_dir / "recording.rrd").is_file():
            raise _Failed("no recording.rrd was written")
