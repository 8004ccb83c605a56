"""The biped's reward for a lock-step episode (`sim.core.kind.Reward`): each control step the
metres the pelvis got further from where it started (in the ground plane); at the end minus
WORK_WEIGHT times the joints' mechanical work over the weight (J / N = m: the height the
work would lift the robot), and -FALL more for a fall (terminal). A walk of all its steps is
truncated: the scenario's step count is its time limit."""

from __future__ import annotations

import math
from typing import Any

from sim.core.kind import Reward

#: the end's penalty for falling over, m
FALL = 1.0
#: metres of reward per metre of lift the joints' work would give
WORK_WEIGHT = 0.1
G = 9.81


class BipedReward(Reward):
    def __init__(self, mass: float, step_time: float) -> None:
        self.weight = mass * G
        self.step_time = step_time
        self.start: tuple[float, float] | None = None
        self.last = 0.0

    def _away(self, obs: dict[str, Any]) -> float:
        x, y = obs["base"]["position"][:2]
        if self.start is None:
            self.start = (x, y)
        return math.hypot(x - self.start[0], y - self.start[1])

    def reset(self, obs: dict[str, Any]) -> None:
        self.start = None
        self.last = self._away(obs)

    def step(self, obs: dict[str, Any], action: Any, state: dict[str, Any] | None) -> float:
        d = self._away(obs)
        progress, self.last = d - self.last, d
        return progress

    def end(self, summary: dict[str, Any]) -> tuple[float, bool]:
        steps = summary.get("sim_time", 0.0) / self.step_time
        work = summary.get("work_per_step", 0.0) * steps
        cost = WORK_WEIGHT * work / self.weight
        if summary.get("fell") or not summary.get("solver_ok", True):
            return -cost - FALL, True
        return -cost, False
