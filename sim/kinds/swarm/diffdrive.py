"""Differential-drive robots: wheel-speed kinematics, limits, the drive model's gains, and the
low-level tracking law from a desired world velocity to wheel speeds.

Drive model (documented simplification). Each wheel is speed controlled by a motor with a
linear torque-speed characteristic, tau = k_m (omega_cmd - omega), k_m = tau_max / omega_max, so
a stalled wheel at full command gives tau_max. Summed over both wheels and written on the body,
this is a velocity-tracking force and torque,

    F = c_lin (v_cmd - v),   c_lin = 2 k_m / R^2
    M = c_rot (w_cmd - w),   c_rot = k_m B^2 / (2 R^2)

(R wheel radius, B wheel base). In Exudyn these are damper connectors to ground whose velocity
offsets are the commanded body velocities, set once per control step: the integration itself
has no Python in it. The no-slip lateral grip of the wheels is modelled with the same damping
c_lin about the commanded (zero) lateral velocity; the caster is ignored. The wheel speeds
w1 (left), w2 (right) are the control input, clipped to +-max_wheel_speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.kinds.swarm.config import RobotsConfig


@dataclass(frozen=True)
class DiffDrive:
    radius: float
    mass: float
    wheel_radius: float
    wheel_base: float
    max_wheel_speed: float
    max_wheel_torque: float

    @classmethod
    def from_config(cls, c: RobotsConfig) -> DiffDrive:
        return cls(
            c.radius, c.mass, c.wheel_radius, c.wheel_base, c.max_wheel_speed, c.max_wheel_torque
        )

    @property
    def inertia(self) -> float:
        """A uniform disc."""
        return 0.5 * self.mass * self.radius**2

    @property
    def max_speed(self) -> float:
        return self.wheel_radius * self.max_wheel_speed

    @property
    def max_yaw_rate(self) -> float:
        return 2 * self.wheel_radius * self.max_wheel_speed / self.wheel_base

    @property
    def c_lin(self) -> float:
        k_m = self.max_wheel_torque / self.max_wheel_speed
        return 2 * k_m / self.wheel_radius**2

    @property
    def c_rot(self) -> float:
        k_m = self.max_wheel_torque / self.max_wheel_speed
        return k_m * self.wheel_base**2 / (2 * self.wheel_radius**2)

    @property
    def max_force(self) -> float:
        """Stall push force of both wheels at full command."""
        return 2 * self.max_wheel_torque / self.wheel_radius

    def body_speeds(self, w1: float, w2: float) -> tuple[float, float]:
        """(v, yaw rate) of wheel speeds left w1, right w2."""
        r = self.wheel_radius
        return 0.5 * r * (w1 + w2), r * (w2 - w1) / self.wheel_base

    def wheel_speeds(self, v: float, yaw_rate: float) -> tuple[float, float]:
        """Wheel speeds for (v, yaw rate), scaled down together to respect the limit (keeps the
        curvature of the commanded arc)."""
        r, b = self.wheel_radius, self.wheel_base
        w1 = (v - 0.5 * b * yaw_rate) / r
        w2 = (v + 0.5 * b * yaw_rate) / r
        peak = max(abs(w1), abs(w2))
        if peak > self.max_wheel_speed:
            s = self.max_wheel_speed / peak
            w1, w2 = w1 * s, w2 * s
        return w1, w2

    def track(self, theta: float, vd: np.ndarray, k_heading: float = 4.0) -> tuple[float, float]:
        """Wheel speeds that follow a desired world velocity vd from heading theta: turn
        towards vd, drive forward with the component of vd along the heading."""
        speed = math.hypot(float(vd[0]), float(vd[1]))
        if speed < 1e-6:
            return 0.0, 0.0
        alpha = (math.atan2(vd[1], vd[0]) - theta + math.pi) % (2 * math.pi) - math.pi
        v = speed * max(math.cos(alpha), 0.0)
        lim = self.max_yaw_rate
        yaw = min(max(k_heading * alpha, -lim), lim)
        return self.wheel_speeds(v, yaw)
