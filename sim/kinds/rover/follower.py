"""The rover's built-in controller, replaceable by any `controller(step, t, obs) -> action`
(an external agent over Zenoh in lock step, say): it sees only the observation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.kinds.rover.config import RoverConfig


class PathFollower:
    """The built-in controller: pursuit of a point ahead on the path, with skid steering.

    The target lies `lookahead` m further along the path than the closest point (searched
    forwards only, so the rover never jumps back where the path doubles back), and is the
    goal itself over the last stretch. With alpha the heading error to it:

    - yaw rate (PI on alpha): KP alpha + KI_YAW integral(alpha), KP = 2 cruise / lookahead
      (pure pursuit's gain for small alpha); skid-steered wheels scrub sideways, so the same
      wheel-speed difference turns the rover far less than a differential drive, and the
      integral supplies what the proportional part alone leaves as a steady heading error;
    - forward speed cruise x max(0, cos alpha) (turning on the spot when facing away), at most
      0.8 x the distance to the goal, rising by at most ACCEL m/s^2; an integral on the
      measured forward speed makes up for the motors' droop under load;
    - wheel speeds (v -+ yaw SKID B / 2) / r, B the track.
    """

    SKID = 4.0
    KI = 1.5
    KI_YAW = 0.5
    ACCEL = 0.5

    def __init__(self, path: np.ndarray, config: RoverConfig):
        self.path = np.asarray(path, float)[:, :2]
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self.s = np.concatenate([[0.0], np.cumsum(seg)])
        self.cfg = config
        self.idx = 0
        self.integral = 0.0
        self.yaw_integral = 0.0
        self.v_ref = 0.0
        self.dt = 1.0 / config.sim.control_hz

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        r = self.cfg.rover
        look = self.cfg.sim.lookahead
        p = np.asarray(obs["pose"]["position"][:2], float)
        yaw = float(obs["pose"]["yaw"])
        window = slice(self.idx, min(len(self.path), self.idx + 40))
        d = np.linalg.norm(self.path[window] - p, axis=1)
        self.idx += int(np.argmin(d))
        s_look = self.s[self.idx] + look
        if s_look >= self.s[-1]:
            target = self.path[-1]
        else:
            target = np.array(
                [
                    np.interp(s_look, self.s, self.path[:, 0]),
                    np.interp(s_look, self.s, self.path[:, 1]),
                ]
            )
        to = target - p
        alpha = math.atan2(to[1], to[0]) - yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        left_to_go = float(np.linalg.norm(self.path[-1] - p))
        v = r.speed * max(0.0, math.cos(alpha))
        v = min(v, 0.8 * left_to_go)
        v = self.v_ref = min(v, self.v_ref + self.ACCEL * self.dt)
        v_meas = float(obs["speed"])
        self.integral = float(np.clip(self.integral + (v - v_meas) * self.dt, -0.5, 0.5))
        v_cmd = v + self.KI * self.integral
        self.yaw_integral = float(np.clip(self.yaw_integral + alpha * self.dt, -1.0, 1.0))
        yaw_rate = 2.0 * r.speed / look * alpha + self.KI_YAW * self.yaw_integral
        half = 0.5 * r.track * self.SKID * yaw_rate
        left, right = (v_cmd - half) / r.wheel_radius, (v_cmd + half) / r.wheel_radius
        return {"wheels": [left, right] * 3}
