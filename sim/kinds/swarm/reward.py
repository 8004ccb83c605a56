"""The swarm kinds' reward for a lock-step episode (`sim.core.kind.Reward`): each control
step the decrease of the distance still to go, in metres: the robots' gaps to the object
(capture progress; a gap closed counts, contact is 0) plus, for the kinds with a goal, the
object's distance to it (push progress). At the end +BONUS when the mission passed
(terminal), nothing when it ran out of time (truncated)."""

from __future__ import annotations

from typing import Any

import numpy as np
import shapely

from sim.core.kind import Reward
from sim.core.transforms import rot

#: the end's reward for a mission that passed, m
BONUS = 1.0


class SwarmReward(Reward):
    def __init__(self, vertices: Any, radius: float, goal: Any = None) -> None:
        # shapely's distance is 0 inside the outline: max(gap, 0) is max(distance - r, 0);
        # a prepared polygon makes it ~7 us for a swarm (the mission's Outline: ~50 us)
        self.outline = shapely.Polygon(np.asarray(vertices, float))
        shapely.prepare(self.outline)
        self.r = radius
        self.goal = None if goal is None else np.asarray(goal, float)
        self.last: float | None = None

    def to_go(self, obs: dict[str, Any]) -> float:
        """m still to go: the robots' gaps to the object plus the object's gap to the goal."""
        obj = np.asarray(obs["object"]["pose"], float)
        robots = np.array([r["pose"][:2] for r in obs["robots"].values()], float)
        local = (robots - obj[:2]) @ rot(float(obj[2]))
        gaps = shapely.distance(self.outline, shapely.points(local)) - self.r
        d = float(np.maximum(gaps, 0.0).sum())
        if self.goal is not None:
            d += float(np.linalg.norm(self.goal - obj[:2]))
        return d

    def reset(self, obs: dict[str, Any]) -> None:
        self.last = self.to_go(obs)

    def step(self, obs: dict[str, Any], action: Any, state: dict[str, Any] | None) -> float:
        d = self.to_go(obs)
        progress = (self.last if self.last is not None else d) - d
        self.last = d
        return progress

    def end(self, summary: dict[str, Any]) -> tuple[float, bool]:
        if summary.get("passed"):
            return BONUS, True
        return 0.0, not summary.get("solver_ok", True)  # a failed solver ends it for good
