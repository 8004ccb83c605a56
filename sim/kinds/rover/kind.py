"""A minimal `rover` kind for the runner (`sim.kind.Kind`): the problem, and one Exudyn drive
per chosen solution as `/rover/state` frames. The presentation (terrain scene, Rerun and
Foxglove entities, pictures, the lecture's table in the summary) is still to come."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sim.frames import Frame, seconds_to_ns
from sim.kind import Simulated
from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.drive import simulate
from sim.kinds.rover.problem import RoverProblem


class RoverKind:
    state_topic = "/rover/state"

    def __init__(self, config: RoverConfig, controller: Any = None):
        self.config = config
        self.problem = RoverProblem(config)
        self.controller = controller

    def describe(self) -> dict[str, Any]:
        t = self.problem.terrain
        return {
            "terrain": {"extent": list(t.extent), "resolution": t.resolution},
            "rocks": [[float(v) for v in r] for r in t.rocks],
            "start": list(self.config.start),
            "goal": list(self.config.goal),
        }

    def static_frames(self) -> list[Frame]:
        return []

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
    ) -> Simulated:
        frames: list[Frame] = []

        def on_record(rec: dict[str, Any]) -> None:
            data = rec | {"t": t0 + rec["t"], "solution": index}
            frame = Frame(self.state_topic, "cosim.RoverState", seconds_to_ns(data["t"]), data)
            if emit is not None:
                emit(frame)
            else:
                frames.append(frame)

        path = np.asarray(solution["path"], float)
        res = simulate(
            self.config, self.problem.terrain, path, controller=self.controller, on_record=on_record
        )
        duration = res.records[-1]["t"] if res.records else 0.0
        return Simulated(frames=frames, summary=res.summary, duration=duration)
