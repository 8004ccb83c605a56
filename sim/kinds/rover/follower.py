"""The rover's built-in controller, replaceable by any `controller(step, t, obs) -> action`
(an external agent over Zenoh in lock step, say): it sees only the observation."""

from __future__ import annotations

import math
from dataclasses import dataclass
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
    - wheel speeds (v -+ yaw SKID B / 2) / r, B the track; with `rover.steering: corner`
      the corner wheels steer instead (`corner_commands`) and the yaw rate is asked as is.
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
        if r.steering == "corner":
            wheels, steer = corner_commands(v_cmd, yaw_rate, self.cfg)
            return {"wheels": wheels.tolist(), "steer": steer.tolist()}
        half = 0.5 * r.track * self.SKID * yaw_rate
        left, right = (v_cmd - half) / r.wheel_radius, (v_cmd + half) / r.wheel_radius
        return {"wheels": [left, right] * 3}


def corner_commands(
    v: float, yaw_rate: float, config: RoverConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (6,) rad/s and corner steering angles (4,) rad for forward speed v and
    yaw rate w, turning about a centre on the middle axle's line (Ackermann-like): wheel i
    at (x_i, y_i) moves at (v - w y_i, w x_i), so it steers to atan(w x_i / (v - w y_i))
    (within +-max_steer) and rolls at that velocity's part along its heading. The middle
    wheels (x = 0) do not steer."""
    r = config.rover
    xy = r.wheel_xy
    vx, vy = v - yaw_rate * xy[:, 1], yaw_rate * xy[:, 0]
    delta = np.arctan(vy / np.where(np.abs(vx) > 1e-9, vx, 1e-9))
    delta = np.clip(delta, -r.max_steer, r.max_steer)
    delta[2:4] = 0.0
    wheels = (vx * np.cos(delta) + vy * np.sin(delta)) / r.wheel_radius
    return wheels, delta[[0, 1, 4, 5]]


@dataclass(frozen=True)
class Rollout:
    """Kinematic drives of padded paths by the follower's law: poses every `dt` s, K + 1 per
    path (K up to the time budget's steps, one beyond the last path's arrival); segment j
    (pose j to j + 1) is driven where `moving[:, j]`."""

    xy: np.ndarray  # (P, K + 1, 2) m
    yaw: np.ndarray  # (P, K + 1) rad
    dt: float
    moving: np.ndarray  # (P, K) bool


def skid_turn(config: RoverConfig) -> tuple[float, float, float]:
    """How the rover turns for the follower's commanded yaw rate w_c (side wheel speeds
    SKID B w_c apart): the yaw balance of the sides' tractions (tyre k = mu N / zone in
    series with the motor: c per wheel) against the scrub mu N |x_i| sat(w |x_i| / zone), on
    level ground with equal loads. Below saturation w = gain w_c, gain = c SKID B sum|y| /
    (2 (c sum y^2 + k sum x^2)); beyond it (w > w_sat, the end wheels slipping past the zone)
    the scrub stops growing and w rises by `beyond` = SKID B sum|y| / (2 sum y^2) per unit
    of w_c. Returns (gain, w_sat, beyond)."""
    r = config.rover
    xy = r.wheel_xy
    load = (r.mass + 6 * 1.5 * r.wheel_mass) * 9.81 / 6  # wheel and leg link each
    zone = config.sim.friction_zone
    k = r.friction * load / zone
    motor = r.max_wheel_torque / r.max_wheel_speed / r.wheel_radius**2
    c = k * motor / (k + motor)
    y2, ay = float(np.sum(xy[:, 1] ** 2)), float(np.sum(np.abs(xy[:, 1])))
    x2 = float(np.sum(xy[:, 0] ** 2))
    skid = PathFollower.SKID * r.track
    gain = c * skid * ay / (2.0 * (c * y2 + k * x2))
    w_sat = zone / max(float(np.abs(xy[:, 0]).max()), 1e-9)
    return gain, w_sat, skid * ay / (2.0 * y2)


def yaw_lag(config: RoverConfig) -> tuple[float, float]:
    """Time constants (s) of the yaw rate's response: the rover's yaw inertia (chassis box,
    wheels and leg links at the wheel positions) over the yaw moment's slope in the yaw
    rate, c sum y^2 + k sum x^2 below saturation and c sum y^2 beyond (see `skid_turn`)."""
    r = config.rover
    xy = r.wheel_xy
    a, b, _ = r.chassis_size
    inertia = r.mass * (a * a + b * b) / 12.0 + 1.5 * r.wheel_mass * float(np.sum(xy**2))
    load = (r.mass + 6 * 1.5 * r.wheel_mass) * 9.81 / 6
    k = r.friction * load / config.sim.friction_zone
    motor = r.max_wheel_torque / r.max_wheel_speed / r.wheel_radius**2
    c = k * motor / (k + motor)
    y2, x2 = float(np.sum(xy[:, 1] ** 2)), float(np.sum(xy[:, 0] ** 2))
    return inertia / (c * y2 + k * x2), inertia / (c * y2)


def rollout(
    paths: np.ndarray, n_points: np.ndarray, config: RoverConfig, dt: float = 0.2
) -> Rollout:
    """The follower's law (`PathFollower`) driving every padded path (P, S, 2) at once,
    kinematically: pure pursuit of the point `lookahead` ahead (searched forwards in a
    window), the speed ramp and the goal slow-down, the yaw PI; the rover turns as
    `skid_turn` says (lagging as `yaw_lag` says) and keeps the speed asked (the
    follower's speed integral makes up for the motors' droop). It stops within
    `sim.goal_tol` of its path's end or after `sim.timeout` path lengths at cruise speed
    (+ 5 s), as the drive does."""
    paths = np.asarray(paths, float)[..., :2]
    P, S, _ = paths.shape
    r, sim = config.rover, config.sim
    look = sim.lookahead
    last_i = np.maximum(np.asarray(n_points, int), 1) - 1
    rows = np.arange(P)
    pts = np.take_along_axis(paths, np.minimum(np.arange(S)[None], last_i[:, None])[..., None], 1)
    s = np.concatenate(
        [np.zeros((P, 1)), np.cumsum(np.linalg.norm(np.diff(pts, axis=1), axis=-1), axis=1)],
        axis=1,
    )
    length = s[:, -1]
    last = pts[rows, last_i]
    corner = r.steering == "corner"
    # steered, the rover turns as asked (no scrub to saturate) within a control step
    gain, w_sat, beyond = (1.0, 1e9, 1.0) if corner else skid_turn(config)
    K = int(np.ceil((sim.timeout * float(length.max(initial=0.0)) / r.speed + 5.0) / dt))
    # heading at the start: towards the point 1 m along (as `drive.heading_of`)
    ahead = pts[rows, np.minimum(_index_at(s, np.minimum(1.0, length)) + 1, last_i)] - pts[:, 0]
    p = pts[:, 0].copy()
    yaw = np.arctan2(ahead[:, 1], ahead[:, 0])
    idx = np.zeros(P, int)
    v_ref = np.zeros(P)
    yaw_int = np.zeros(P)
    active = (length > 0) & (np.linalg.norm(last - p, axis=1) > sim.goal_tol)
    xy_out = np.repeat(p[:, None], K + 1, axis=1)
    yaw_out = np.repeat(yaw[:, None], K + 1, axis=1)
    moving = np.zeros((P, K), bool)
    win = np.arange(40)[None]
    seg = np.diff(s, axis=1)
    shortest = float(seg[seg > 1e-9].min()) if np.any(seg > 1e-9) else look
    ahead_win = np.arange(min(S, int(np.ceil(look / shortest)) + 2))[None]
    a = np.nonzero(active)[0]  # the rows still driving
    rate_now = np.zeros(P)
    tau_lin, tau_sat = (1.0 / sim.control_hz,) * 2 if corner else yaw_lag(config)
    fast, slow = 1.0 - math.exp(-dt / tau_lin), 1.0 - math.exp(-dt / tau_sat)
    for j in range(K):
        if len(a) == 0:
            # every path driven: keep one step standing (the speeds' differences see it)
            # and drop the rest of the time budget
            xy_out[:, j + 1 :], yaw_out[:, j + 1 :] = p[:, None], yaw[:, None]
            keep = min(j + 1, K)
            return Rollout(
                xy=xy_out[:, : keep + 1], yaw=yaw_out[:, : keep + 1], dt=dt, moving=moving[:, :keep]
            )
        moving[a, j] = True
        pa, ya, la = p[a], yaw[a], last_i[a]
        ra = np.arange(len(a))
        w = np.minimum(idx[a, None] + win, la[:, None])
        q = pts[a[:, None], w] - pa[:, None]
        ia = w[ra, np.argmin(q[..., 0] ** 2 + q[..., 1] ** 2, axis=1)]
        idx[a] = ia
        s_look = s[a, ia] + look
        # the last point at or before s_look, searched ahead of the closest one
        k = np.minimum(ia[:, None] + ahead_win, la[:, None])
        i0 = k[ra, (s[a[:, None], k] <= s_look[:, None]).sum(1) - 1]
        i0 = np.minimum(i0, np.maximum(la - 1, 0))
        i1 = np.minimum(i0 + 1, la)
        s0, s1 = s[a, i0], s[a, i1]
        f = np.clip((s_look - s0) / np.where(s1 > s0, s1 - s0, 1.0), 0.0, 1.0)
        p0, p1 = pts[a, i0], pts[a, i1]
        target = np.where((s_look >= length[a])[:, None], last[a], p0 + f[:, None] * (p1 - p0))
        to = target - pa
        alpha = np.arctan2(to[:, 1], to[:, 0]) - ya
        alpha = np.arctan2(np.sin(alpha), np.cos(alpha))
        gone = last[a] - pa
        v = np.minimum(
            r.speed * np.maximum(0.0, np.cos(alpha)), 0.8 * np.sqrt(np.sum(gone**2, axis=1))
        )
        v = np.minimum(v, v_ref[a] + PathFollower.ACCEL * dt)
        v_ref[a] = v
        yaw_int[a] = np.clip(yaw_int[a] + alpha * dt, -1.0, 1.0)
        cmd = 2.0 * r.speed / look * alpha + PathFollower.KI_YAW * yaw_int[a]
        free = np.abs(cmd) * gain
        target = np.sign(cmd) * np.where(
            free <= w_sat, free, w_sat + beyond * (np.abs(cmd) - w_sat / gain)
        )
        # the yaw rate follows with the lag of the rover's yaw inertia against the yaw
        # moment's slope (far longer once the ends scrub at full friction)
        lag = np.where(np.abs(target) <= w_sat, fast, slow)
        rate = rate_now[a] + (target - rate_now[a]) * lag
        rate_now[a] = rate
        heading = ya + 0.5 * rate * dt
        p[a] = pa + (v * dt)[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
        yaw[a] = ya + rate * dt
        xy_out[:, j + 1], yaw_out[:, j + 1] = p, yaw
        gone = last[a] - p[a]
        a = a[np.sum(gone**2, axis=1) > sim.goal_tol**2]
    return Rollout(xy=xy_out, yaw=yaw_out, dt=dt, moving=moving)


def _index_at(s: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Per row of cumulative lengths s (P, S), the last index i with s[i] <= at."""
    return np.maximum((s <= at[:, None]).sum(axis=1) - 1, 0)
