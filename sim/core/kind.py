"""What a scenario kind gives the runner (`tools/runner.py`), in the order the runner uses it.

    kind = KindClass(config)            # config: the kind's pydantic model
    kind.problem                        # a Problem, or None to skip the GA/refinement
    kind.static_frames()                # frames at t = 0 (scene outlines, candidates)
    kind.simulate(solution, index, t0, emit)  # one chosen solution in Exudyn -> Simulated
    kind.describe()                     # kind-level facts merged into result.json

`solution` is the dict the runner put in result.json (objectives, stage, and what
`problem.decode` returned). Simulations are laid end to end on `sim_time`, each from `t0`.
`emit(frame)` may be called during the simulation with frames as they are made (a long
simulation streams live); the frames returned in `Simulated` follow them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from sim.core.frames import Frame
from sim.core.problem import Problem


@dataclass(frozen=True)
class Simulated:
    """Frames of one simulation and its figures for the solution in result.json."""

    frames: list[Frame]
    summary: dict[str, Any]
    duration: float


class Kind(Protocol):
    state_topic: str
    problem: Problem | None

    def static_frames(self) -> list[Frame]: ...

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
    ) -> Simulated: ...

    def describe(self) -> dict[str, Any]: ...
