"""The `push` and `capture_and_push` kinds: cooperative pushing to a goal (lecture 20).

`push` starts from a captured configuration: given places (`robots.places`, arc fractions of
the boundary) or, without them, places from the same placement GA as swarm_capture. Every
decision interval a small GA picks the active robots (`sim.kinds.swarm.push_ga`); see
`sim.kinds.swarm.mission` for the phases.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.core.polygon import arc_points
from sim.kinds.swarm.config import SwarmBase
from sim.kinds.swarm.kind import SwarmKindBase, places_from_solution
from sim.kinds.swarm.mission import Places


class PushKind(SwarmKindBase):
    mode = "push"
    state_topic = "/push/state"

    def __init__(self, config: SwarmBase, controller: Any = None):
        super().__init__(config, controller)
        if config.robots.places is not None:
            self.problem = None  # the places are given: nothing to optimise

    def _places(self, solution: dict[str, Any] | None) -> Places:
        if solution and "robots" in solution:
            return places_from_solution(solution)
        fr = self.config.robots.places
        if fr is None:
            raise ValueError("push needs robots.places or a solution with places")
        pts, nrm = arc_points(self.config.object.vertices, np.asarray(fr, float))
        return Places(pts, nrm)


class CaptureAndPushKind(SwarmKindBase):
    mode = "capture_and_push"
    state_topic = "/capture_and_push/state"
