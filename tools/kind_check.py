"""A checker for scenario kinds, like Gymnasium's `env_checker`: tells a kind author what their
kind gets wrong against the contract in `sim.core.kind`, from the registry entry to a whole
recorded run (`cosim check KIND`).

Each check that fails adds a line saying what is wrong and where; later checks that need an
earlier one are skipped. The run checks use the kind's example scenario (or the one given)
with the spec's `smoke` overrides, so they take seconds.
"""

from __future__ import annotations

import json
import math
import tempfile
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from jsonschema import Draft202012Validator

from sim.core import registry
from sim.core.config import CostItem, ScenarioBase
from sim.core.frames import Frame
from sim.core.kind import Kind, LockStepSpec, Table, Views
from sim.core.problem import Evaluation, Problem


@dataclass
class CheckReport:
    kind: str
    passed: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


class _Failed(Exception):
    pass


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


def check_kind(name: str, scenario: Path | None = None, run: bool = True) -> CheckReport:
    """Check kind `name`; with `run`, also a recorded run, its determinism and its replay."""
    report = CheckReport(name)

    def check(what: str, fn: Callable[[], Any]) -> Any:
        try:
            value = fn()
        except _Failed as exc:
            report.problems.append(f"{what}: {exc}")
            raise
        except Exception as exc:
            report.problems.append(f"{what}: {type(exc).__name__}: {exc}")
            raise _Failed(str(exc)) from None
        report.passed.append(what)
        return value

    try:
        spec = check("registry entry", lambda: _spec(name))
        config_cls = check("config class", lambda: _config_class(spec))
        text, file = check("example scenario", lambda: _scenario_text(spec, scenario))
        config = check("example validates", lambda: _parse(text, file, spec.smoke, config_cls))
        check("cost()", lambda: _cost(config))
        check("lockstep()", lambda: _lockstep(config))
        kind = check("kind class", lambda: _kind(spec, config))
        check("problem", lambda: _problem(kind.problem, config.seed))
        check("views() and static_frames()", lambda: _frames(kind))
        if run:
            check("a recorded run, twice, and its replay", lambda: _runs(config, kind))
    except _Failed:
        pass
    return report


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


def _scenario_text(spec: registry.KindSpec, scenario: Path | None) -> tuple[str, str]:
    if scenario is not None:
        return scenario.read_text(encoding="utf-8"), str(scenario)
    found = example_text(spec)
    if found is None:
        raise _Failed("the KindSpec has no example: give one with --scenario FILE")
    return found


def _parse(text: str, file: str, smoke: tuple[str, ...], cls: type) -> ScenarioBase:
    from sim.core.scenario import parse_scenario

    config = parse_scenario(text, file, list(smoke))
    if not isinstance(config, cls):
        raise _Failed(f"the scenario's kind is {config.kind!r}, not this kind")
    return config


def _cost(config: ScenarioBase) -> None:
    items = config.cost()
    for item in items:
        if not isinstance(item, CostItem) or not math.isfinite(float(item.value)):
            raise _Failed(f"cost() must return CostItems with finite values, got {item!r}")


def _lockstep(config: ScenarioBase) -> None:
    spec = config.lockstep()
    if spec is None:
        return
    if not isinstance(spec, LockStepSpec):
        raise _Failed("lockstep() must return a sim.core.kind.LockStepSpec or None")
    for which in ("observation_schema", "action_schema"):
        Draft202012Validator.check_schema(getattr(spec, which))


def _kind(spec: registry.KindSpec, config: ScenarioBase) -> Kind:
    cls = registry.load(spec.kind)
    if not (isinstance(cls, type) and issubclass(cls, Kind)):
        raise _Failed(f"{spec.kind} must be a subclass of sim.core.kind.Kind")
    kind = cls(config)
    if not kind.state_topic.startswith("/") or kind.state_topic.startswith("/optim/"):
        raise _Failed(f"state_topic {kind.state_topic!r} must be '/<kind>/state'")
    return kind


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
    json.dumps(problem.decode(X[0]), allow_nan=False)


def _frames(kind: Kind) -> None:
    from bridge import schemas

    if not isinstance(kind.views(), Views):
        raise _Failed("views() must return a sim.core.kind.Views")
    schemas.validate("cosim.Views", kind.views().to_json())
    for frame in kind.static_frames():
        _frame_ok(frame, "static_frames()")


def _frame_ok(frame: Any, where: str) -> None:
    from bridge import schemas

    if not isinstance(frame, Frame):
        raise _Failed(
            f"{where} must give sim.core.frames.Frame objects, got {type(frame).__name__}"
        )
    json.dumps(frame.data, allow_nan=False)
    if frame.schema.startswith("foxglove."):
        errors = schemas.errors(frame.schema, frame.data)
        if errors:
            raise _Failed(
                f"{where}: {frame.schema} on {frame.topic} breaks Foxglove's schema: {errors[0]}"
            )


def _runs(config: ScenarioBase, kind: Kind) -> None:
    from bridge.mcap_read import read_attachment, read_frames
    from bridge.replay import frames_equal
    from sim.core.scenario import parse_scenario
    from tools.runner import RunOptions, run_config

    with tempfile.TemporaryDirectory() as tmp:
        first = run_config(config, RunOptions(out=Path(tmp) / "a"))
        # as `cosim replay --verify` does: again from the scenario the recording carries
        text = read_attachment(first.run_dir / "recording.mcap", "scenario.yaml").decode()
        again = parse_scenario(text, "recording.mcap:scenario.yaml")
        second = run_config(again, RunOptions(out=Path(tmp) / "b", rerun=False, plots=False))
        frames = list(read_frames(first.run_dir / "recording.mcap"))
        topics = {f.topic for f in frames}
        if kind.state_topic not in topics:
            raise _Failed(f"the run recorded nothing on the state topic {kind.state_topic}")
        for frame in frames:
            _frame_ok(frame, "the recorded run")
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
