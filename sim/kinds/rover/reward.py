"""The rover's reward for a lock-step episode (`sim.core.kind.Reward`): metres of progress
towards the goal each control step; at the end +BONUS for reaching the goal, -BONUS for
tipping over or leaving the terrain (both terminal), nothing when the time budget ran out
(truncated)."""

from __future__ import annotations

import math
from typing import Any

from sim.core.kind import Reward

#: the end's reward for reaching the goal (and its negative for a crash), m of progress
BONUS = 10.0


class RoverReward(Reward):
    def __init__(self, goal: tuple[float, float]) -> None:
        self.goal = goal
        self.last: float | None = None

    def _distance(self, obs: dict[str, Any]) -> float:
        x, y = obs["pose"]["position"][:2]
        return math.hypot(x - self.goal[0], y - self.goal[1])

    def reset(self, obs: dict[str, Any]) -> None:
        self.last = self._distance(obs)

    def step(self, obs: dict[str, Any], action: Any, state: dict[str, Any] | None) -> float:
        d = self._distance(obs)
        progress = (self.last if self.last is not None else d) - d
        self.last = d
        return progress

    def end(self, summary: dict[str, Any]) -> tuple[float, bool]:
        if summary.get("reached"):
            return BONUS, True
        if summary.get("ended") == "time budget used up":
            return 0.0, False
        return -BONUS, True  # tipped over, left the terrain
