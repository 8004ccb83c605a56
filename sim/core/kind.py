"""The contract between a scenario kind and the rest of cosim, in the order it is used.

A kind is one package (built in under `sim/kinds/<name>/`, or any installed package that
declares it under the `cosim.kinds` entry-point group, see `sim.core.registry`). It provides
two classes, named in its `KindSpec`:

**The config** (a pydantic model extending `sim.core.config.ScenarioBase`; imported by
`cosim validate`, so keep it light: no Exudyn or CasADi at module level)

    config = Config.model_validate(data)  # located errors: raise FieldValueError("a.b", msg)
    config.cost()                         # [CostItem]: checked against the server's caps
    config.lockstep()                     # LockStepSpec | None: an external controller?

**The kind** (a subclass of `Kind`; imported when a run starts)

    kind = KindClass(config)
    kind.problem                          # a Problem for the GA/refinement, or None
    kind.views()                          # Views: how a reviewer sees it (Rerun blueprint)
    kind.static_frames()                  # frames at t = 0 (scene outlines, candidates)
    kind.topics()                         # {topic: schema} of every frame it may write
    kind.simulate(solution, index, t0, emit, controller)  # one chosen solution -> Simulated
    kind.describe()                       # kind-level facts: result.json and object.json
    kind.figures(run_dir, solutions, history)  # the kind's own PNGs in the run folder
    kind.summary(result)                  # [Table]: what the CLI prints after a run
    kind.agent_policy()                   # the built-in controller as a lock-step policy
    kind.reward()                         # how a lock-step episode scores (Gymnasium)

`solution` is the dict the runner put in result.json (objectives, stage, and what
`problem.decode` returned). Simulations are laid end to end on `sim_time`, each from `t0`.
`emit(frame)` may be called during the simulation with frames as they are made (a long
simulation streams live); the frames returned in `Simulated` follow them. `controller`, when
the scenario's `lockstep()` asks for one, is a callable `controller(step, t, obs) -> action`
that answers with the external agent's action (already checked against `action_schema`); it
has `held` (None, or how many steps the agent missed) for the summary.
"""

from __future__ import annotations

import itertools
import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from sim.core.frames import Frame
from sim.core.problem import Objective, Problem

Emit = Callable[[Frame], None]
Policy = Callable[[int, float, dict[str, Any]], Any]


@dataclass(frozen=True)
class Simulated:
    """Frames of one simulation and its figures for the solution in result.json (its
    `verification`); a `passed` bool there is the check's verdict, shown in the pictures."""

    frames: list[Frame]
    summary: dict[str, Any]
    duration: float


@dataclass(frozen=True)
class Cell:
    """A table cell; `alarm` ones are shown in red (a failed check, an infeasible result)."""

    text: str
    alarm: bool = False


@dataclass(frozen=True)
class Column:
    name: str
    numeric: bool = False  # right-aligned


@dataclass(frozen=True)
class Table:
    """A summary table for the terminal. Without `columns` it is a two-column list of
    (label, value) rows without a header."""

    title: str
    rows: list[list[str | Cell]]
    columns: list[Column] | None = None
    caption: str = ""


RGB = tuple[int, int, int]  # 0-255


@dataclass(frozen=True)
class Series:
    """One line of a plot (or one lane of a state plot): a state leaf's entity path, where `*`
    stands for one level (`push/state/robots/*/gap`, one series per robot), and the name the
    legend shows, in which `{0}`, `{1}`, ... are the levels the `*`s matched (`"robot r{0}"`)."""

    path: str
    name: str = ""
    color: RGB | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"path": self.path, "name": self.name}
        if self.color is not None:
            out["color"] = list(self.color)
        return out


@dataclass(frozen=True)
class State:
    """How a state plot shows one value of its leaves: `value` as text (`"true"`, `"push"`,
    `"3"`; `"*"`: any value not listed), `label` with `{name}` (the series name) and `{value}`."""

    value: str
    label: str = "{value}"
    color: RGB | None = None

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"value": self.value, "label": self.label}
        if self.color is not None:
            out["color"] = list(self.color)
        return out


@dataclass(frozen=True)
class Plot:
    """A view of the Rerun blueprint over state leaves: entity paths of leaves (or `path/**`
    subtrees), e.g. `push/state/distance_to_goal`, or `Series` with names and colours.

    One plot shows one quantity (its unit in the name) in at most a dozen series. With
    `states` the leaves are drawn as lanes of discrete states over time (a phase, an on/off
    flag, which solution is simulated) instead of lines; a leaf shown as states is not also
    plotted as a signal."""

    name: str
    contents: tuple[str | Series, ...]
    timeline: Literal["sim_time", "generation"] = "sim_time"
    states: tuple[State, ...] | None = None

    @property
    def series(self) -> tuple[Series, ...]:
        return tuple(c if isinstance(c, Series) else Series(c) for c in self.contents)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "name": self.name,
            "contents": [s.path for s in self.series],
            "timeline": self.timeline,
            "series": [s.to_json() for s in self.series],
        }
        if self.states is not None:
            out["states"] = [s.to_json() for s in self.states]
        return out


_DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi), "m^2": ("m²", 1.0), "m^3": ("m³", 1.0)}


@dataclass(frozen=True)
class Axis:
    """An objective as charts show it: values times `scale` in `unit` (radians in degrees)."""

    name: str
    label: str
    unit: str = ""
    scale: float = 1.0
    sense: Literal["min", "max"] = "min"

    @classmethod
    def of(cls, objective: Objective) -> Axis:
        unit, scale = _DISPLAY_UNITS.get(objective.unit, (objective.unit, 1.0))
        label = objective.label or objective.name.replace("_", " ")
        return cls(objective.name, label, unit, scale, objective.sense)

    @property
    def title(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "label": self.label,
            "unit": self.unit,
            "scale": self.scale,
            "sense": self.sense,
        }


@dataclass(frozen=True)
class Camera:
    """Where a 3D scene view looks: it follows scene entity `follow` (the robot) from behind
    its motion, `elevation` degrees above it and turned `azimuth` degrees to its left, near
    enough that about `span` m of the scene fills the view's height."""

    follow: str
    span: float
    azimuth: float = 30.0
    elevation: float = 30.0

    def to_json(self) -> dict[str, Any]:
        return {
            "follow": self.follow,
            "span": self.span,
            "azimuth": self.azimuth,
            "elevation": self.elevation,
        }


@dataclass(frozen=True)
class StepChart:
    """A chart of what the optimiser did step by step inside one solution, when that is not a
    GA's generations (a walk's footstep NLPs, solved one after the other): `field` is the
    list in the solution (result.json), `value` the number of each item plotted against the
    step number, in `unit`; items whose `feasible` key is false are marked."""

    field: str
    value: str
    label: str
    unit: str = ""
    step: str = "step"
    feasible: str = "feasible"

    def to_json(self) -> dict[str, Any]:
        return {
            "field": self.field,
            "value": self.value,
            "label": self.label,
            "unit": self.unit,
            "step": self.step,
            "feasible": self.feasible,
        }


@dataclass(frozen=True)
class Views:
    """How a reviewer sees the kind in Rerun. Sent once as a `/views` frame, so replays and
    live viewers build the same blueprint from the recording alone.

    - `scene`: a 2D (top-down, y up) or 3D scene.
    - `plots`: the views of state leaves worth showing, one quantity each.
    - `objectives`: how the optimiser's objectives are labelled and scaled on chart axes.
    - `pareto`: the (x, y) objective pairs shown as Pareto charts.
    - `focus`: ids of scene entities the 2D scene view frames (over the whole run); empty:
      everything drawn.
    - `camera`: how the 3D scene view follows the robot (None: Rerun's default eye).
    - `hidden`: ids of scene entities drawn but hidden when the view opens (the eye icon in
      Rerun's blueprint panel shows them).
    - `legend`: (what a marker looks like, what it means), listed in a panel by the scene.
    - `solution`: the state leaf whose value is the index (in result.json) of the solution
      being simulated; its lane is coloured by each solution's outcome (its verification's
      `passed`), which `outcomes` words as (passed, failed), e.g. ("held", "slipped").
    - `steps`: charts of the optimiser's progress inside a solution (see `StepChart`).
    """

    scene: Literal["2d", "3d"] = "2d"
    plots: tuple[Plot, ...] = ()
    objectives: tuple[Axis, ...] = ()
    pareto: tuple[tuple[str, str], ...] = ()
    focus: tuple[str, ...] = ()
    camera: Camera | None = None
    hidden: tuple[str, ...] = ()
    legend: tuple[tuple[str, str], ...] = ()
    solution: str = ""
    outcomes: tuple[str, str] = ("passed", "failed")
    steps: tuple[StepChart, ...] = ()

    def to_json(self) -> dict[str, Any]:
        out = {
            "scene": self.scene,
            "plots": [p.to_json() for p in self.plots],
            "objectives": [a.to_json() for a in self.objectives],
            "pareto": [list(pair) for pair in self.pareto],
            "focus": list(self.focus),
            "solution": self.solution,
            "outcomes": list(self.outcomes),
            "steps": [c.to_json() for c in self.steps],
        }
        if self.camera is not None:
            out["camera"] = self.camera.to_json()
        if self.hidden:
            out["hidden"] = list(self.hidden)
        if self.legend:
            out["legend"] = [list(item) for item in self.legend]
        return out


@dataclass(frozen=True)
class LockStepSpec:
    """A lock-step co-simulation: each control step the simulation publishes an observation
    and waits for `agent`'s action. Both are plain JSON described by JSON Schemas (draft
    2020-12); actions are checked against `action_schema` as they arrive, and a bad one fails
    the run with the path of the offending field."""

    agent: str
    timeout_s: float
    on_timeout: Literal["hold", "abort"]
    wait_s: float
    observation_schema: dict[str, Any]
    action_schema: dict[str, Any]
    default_action: Any = None
    #: what in the scenario asked for it, for messages ("controller.kind is zenoh")
    source: str = "controller.kind is zenoh"


class Reward:
    """How an episode of a lock-step simulation scores, for reinforcement learning
    (`tools/gym.py`, Gymnasium's reward, termination and truncation). `Kind.reward()` gives a
    fresh one per episode.

    `reset(obs)` sees the first observation; `step(obs, action, state)` is called at each
    control step after the first with the observation the last `action` led to and the
    kind's latest state record (the data of its `state_topic` frame, or None; it may lag the
    observation by a step); `end(summary)` once the simulation has returned, with its summary
    (the solution's `verification`), and gives the last reward and whether the episode
    terminated (a terminal state: goal reached, fallen over) rather than being truncated (its
    time budget ran out). This default scores nothing and ends terminated."""

    def reset(self, obs: dict[str, Any]) -> None:
        return None

    def step(self, obs: dict[str, Any], action: Any, state: dict[str, Any] | None) -> float:
        return 0.0

    def end(self, summary: dict[str, Any]) -> tuple[float, bool]:
        return 0.0, True


def spread_pairs(names: list[str], most: int = 4) -> tuple[tuple[str, str], ...]:
    """Up to `most` objective pairs in which every objective appears about as often (four
    objectives: f1-f2, f3-f4, f1-f3, f2-f4), not every projection against the first."""
    left = list(itertools.combinations(range(len(names)), 2))
    used = [0] * len(names)
    out: list[tuple[int, int]] = []
    while left and len(out) < most:
        pair = min(left, key=lambda p: (max(used[p[0]], used[p[1]]), used[p[0]] + used[p[1]]))
        left.remove(pair)
        out.append(pair)
        used[pair[0]] += 1
        used[pair[1]] += 1
    return tuple((names[i], names[j]) for i, j in out)


class Kind(ABC):
    """Base class of the kinds: the methods the runner, CLI, sinks and server call. Defaults
    cover a kind with no pictures of its own, no lock-step and no summary table."""

    #: MCAP topic of the per-step state (`/<kind>/state`)
    state_topic: str = "/state"
    #: schema of the `state_topic` frames (`cosim.<Name>State`, a file in the kind's
    #: package); None: not announced, a live viewer advertises it at its first frame
    state_schema: str | None = None
    #: the name of the simulation stage in progress bars and the timing line
    simulate_label: str = "simulate"
    #: the two objectives a Pareto picture shows as (x, y); None: every pair
    pareto_axes: tuple[str, str] | None = None

    def __init__(self, config: Any) -> None:
        self.config = config
        self.problem: Problem | None = None

    def views(self) -> Views:
        """The scene and plots a reviewer sees; the default labels the optimiser's objectives
        and shows `pareto_axes` (else every pair, up to three) as Pareto charts. Kinds that
        add plots start from `super().views()`."""
        if self.problem is None:
            return Views()
        objectives = self.problem.objectives
        if self.pareto_axes is not None:
            pairs: tuple[tuple[str, str], ...] = (self.pareto_axes,)
        else:
            pairs = spread_pairs([o.name for o in objectives])
        return Views(objectives=tuple(Axis.of(o) for o in objectives), pareto=pairs)

    def static_frames(self) -> list[Frame]:
        return []

    def topics(self) -> dict[str, str]:
        """Every topic the kind's frames may go to, with its schema name, so live viewers
        announce them before the run starts (a Foxglove client can subscribe only to what it
        was told of). The default: the state, the scene and the log; a kind that writes more
        adds to `super().topics()`. A topic may be announced and stay empty."""
        state = {self.state_topic: self.state_schema} if self.state_schema else {}
        return state | {"/scene": "foxglove.SceneUpdate", "/log": "foxglove.Log"}

    @abstractmethod
    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Emit | None = None,
        controller: Any = None,
    ) -> Simulated: ...

    def describe(self) -> dict[str, Any]:
        return {}

    def figures(
        self, run_dir: Path, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
    ) -> None:
        """Write the kind's own pictures into `run_dir` (the Pareto and convergence pictures
        are drawn for every kind by the runner)."""
        return None

    def summary(self, result: dict[str, Any]) -> list[Table]:
        """The tables the CLI prints after a run (`result` is result.json)."""
        return []

    def agent_policy(self) -> Policy | None:
        """A fresh instance of the built-in controller as a lock-step policy (step, t, obs) ->
        action, for example agents (`python -m tools.agent`); None if there is none."""
        return None

    def reward(self) -> Reward:
        """A fresh scorer of one lock-step episode (see `Reward`); the default scores 0."""
        return Reward()
