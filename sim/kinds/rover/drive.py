"""One Exudyn drive along a chosen path: control loop, per-step records, and the summary.

`simulate(config, terrain, path)` builds `exudyn_model.RoverWorld`, starts the rover at the
path's start facing along it, and each control step hands a plain-JSON observation to
`controller(step, t, obs)` (default `follower.PathFollower`), expecting
`{"wheels": [w1, ..., w6]}` (rad/s, wheels numbered as the lecture's A1..A6: front, middle,
rear axle, left then right). It stops within `sim.goal_tol` of the goal or after
`sim.timeout` path lengths at cruise speed.

Records (one per control step, plain dicts): t, chassis position and quaternion (x, y, z, w),
and per wheel omega (rad/s), traction T and normal force N (N, from the contact), motor
torque (N m), command (rad/s) and contact point (m). The summary: reached, time, f1..f4
computed from the drive (as `objectives` defines them, with measured wheel speeds, contact
forces and motor torques over the distance and time actually driven), the quasi-static
model's f1..f4 on the driven track (at the recorded poses, yaw rates and speeds: see
`PathEvaluator.evaluate_poses`), their relative differences, f3 of both split into its
terrain and turning parts, the driven path length, and checks that the run is
physical: wheel penetration, loads, lift-offs, vertical speed, and the energy balance
(motor work = potential + kinetic energy gained + energy dissipated, dissipation >= 0).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from sim.kinds.rover.config import OBJECTIVE_NAMES, RoverConfig
from sim.kinds.rover.exudyn_model import Controller, RoverWorld, TreeState
from sim.kinds.rover.follower import PathFollower
from sim.kinds.rover.objectives import UNLOADED, PathEvaluator
from sim.kinds.rover.quasistatic import G, turning_power, wheel_ratio
from sim.kinds.rover.terrain import Terrain

#: normal force (N) below which a wheel counts as off the ground
CONTACT_FLOOR = 1.0
#: integration steps between the energy and contact samples
SAMPLE_EVERY = 8
#: rad of chassis tilt at which the rover counts as tipped over (the run stops)
TIPPED = 1.0


@dataclass
class DriveResult:
    records: list[dict[str, Any]]
    summary: dict[str, Any]
    wall_s: float  # for benchmarks; not in the summary (deterministic)


class ActionError(ValueError):
    """A controller's action that is not {"wheels": six finite numbers}."""


def wheel_speeds(action: Any) -> np.ndarray:
    try:
        w = np.asarray(action["wheels"], dtype=float)
    except (TypeError, KeyError, ValueError) as exc:
        raise ActionError(f"action must be {{'wheels': [w1..w6]}}, got {action!r}") from exc
    if w.shape != (6,) or not np.all(np.isfinite(w)):
        raise ActionError(f"action wheels must be six finite numbers, got {action!r}")
    return w


def steering_angles(action: Any) -> np.ndarray | None:
    """The action's corner-wheel steering angles (4,), rad, or None if it gives none."""
    if not isinstance(action, dict) or action.get("steer") is None:
        return None
    try:
        a = np.asarray(action["steer"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ActionError(f"action steer must be four numbers, got {action!r}") from exc
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ActionError(f"action steer must be four finite numbers, got {action!r}")
    return a


def heading_of(path: np.ndarray, span: float = 1.0) -> float:
    """Heading (rad) from the path's start to its point `span` m along."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1))])
    j = min(int(np.searchsorted(s, span)), len(path) - 1)
    d = path[j, :2] - path[0, :2]
    return math.atan2(d[1], d[0])


def simulate(
    config: RoverConfig,
    terrain: Terrain,
    path: np.ndarray,
    controller: Controller | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    duration: float | None = None,
) -> DriveResult:
    """Drive the rover along `path` (k, 2 or 3) in Exudyn; see the module docstring.
    `on_record` sees each record as it is made (live streaming); `duration` (s) overrides
    the time budget."""
    path = np.asarray(path, float)[:, :2]
    start = path[0]
    goal = np.asarray(config.goal, float)
    world = RoverWorld(config, terrain, start, heading_of(path))
    ctrl = controller if controller is not None else PathFollower(path, config)
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    budget = (
        duration if duration is not None else config.sim.timeout * length / config.rover.speed + 5.0
    )
    meter = _Meter(world, config, goal)
    step = [0]

    def on_control(s: TreeState) -> bool:
        obs = meter.observe(s)
        if meter.arrived is not None or meter.stopped is not None:
            return False
        if step[0] == 0:  # an external agent learns the path it is to follow
            obs["path"] = [[float(x), float(y)] for x, y in path]
        action = ctrl(step[0], s.t, obs)
        measured = s.v[world.wheel_idx]
        w = world.set_wheels(wheel_speeds(action), measured, meter.normals)
        steer = steering_angles(action)
        if steer is not None and world.corner:
            world.set_steering(steer)
        rec = meter.record(s, w)
        if on_record is not None:
            on_record(rec)
        step[0] += 1
        return True

    t0 = time.perf_counter()
    ok = world.run(budget, on_control, meter.sample, SAMPLE_EVERY)
    wall = time.perf_counter() - t0
    summary = meter.summary(ok, PathEvaluator(terrain, config))
    return DriveResult(records=meter.records, summary=summary, wall_s=wall)


class _Meter:
    """Turns tree states into observations, records and the summary."""

    def __init__(self, world: RoverWorld, config: RoverConfig, goal: np.ndarray):
        self.w = world
        self.cfg = config
        self.goal = goal
        self.records: list[dict[str, Any]] = []
        self.arrived: float | None = None
        self.stopped: str | None = None  # why the run ended early, if it did
        self.work = 0.0  # J, motor work at the wheels
        self.energy_start: float | None = None
        self.max_pen = 0.0
        self.max_vz = 0.0
        self.lifted = 0
        self.samples = 0
        self.dt = world.dt
        self._last_state: TreeState | None = None
        self._wh: dict[str, np.ndarray] = {}

    # -- per step -----------------------------------------------------------------------
    def _wheels(self, s: TreeState) -> dict[str, np.ndarray]:
        w = self.w
        omega = s.v[w.wheel_idx]
        traction = -s.Q[w.wheel_idx] / w.r
        normal = s.Q[w.leg_idx]
        torque = w.d_motor * (w.commands - omega)
        hubs = w.hubs(s.q)
        h, nrm = w.mesh.height(hubs[:, :2])
        ground = np.column_stack([hubs[:, :2], h])
        gap = np.einsum("ij,ij->i", hubs - ground, nrm) - w.r  # < 0: penetration
        contact = hubs - w.r * nrm
        return {
            "omega": omega,
            "traction": traction,
            "normal": normal,
            "torque": torque,
            "contact": contact,
            "gap": gap,
        }

    def observe(self, s: TreeState) -> dict[str, Any]:
        q, v = s.q, s.v
        rot = self.w.rotation(q)
        yaw = float(q[3])
        wh = self._wheels(s)
        self._wh = wh
        if self.energy_start is None:
            self.energy_start = self._energy(s)
        dist = float(np.linalg.norm(q[:2] - self.goal))
        if dist <= self.cfg.sim.goal_tol and self.arrived is None and s.t > 0:
            self.arrived = s.t
        up = rot.as_matrix()[2, 2]
        if up < math.cos(TIPPED):
            self.stopped = f"tipped over ({math.degrees(math.acos(min(1.0, up))):.0f} deg)"
        xs, ys = self.w.mesh.xs, self.w.mesh.ys
        hub_xy = wh["contact"][:, :2]
        if (
            hub_xy[:, 0].min() < xs[0]
            or hub_xy[:, 0].max() > xs[-1]
            or hub_xy[:, 1].min() < ys[0]
            or hub_xy[:, 1].max() > ys[-1]
        ):
            self.stopped = "left the terrain"
        forward = float(v[0] * math.cos(yaw) + v[1] * math.sin(yaw))
        return {
            "t": s.t,
            "pose": {
                "position": [float(x) for x in q[:3]],
                "orientation": [float(x) for x in rot.as_quat()],
                "yaw": yaw,
                "pitch_down": float(q[4]),
                "roll": float(q[5]),
            },
            "velocity": [float(x) for x in v[:3]],
            "speed": forward,
            "yaw_rate": float(v[3]),
            "wheels": [
                {
                    "omega": float(wh["omega"][i]),
                    "torque": float(wh["torque"][i]),
                    "traction": float(wh["traction"][i]),
                    "normal": float(wh["normal"][i]),
                }
                for i in range(6)
            ],
            "goal": [float(x) for x in self.goal],
            "distance_to_goal": dist,
        }

    def record(self, s: TreeState, command: np.ndarray) -> dict[str, Any]:
        wh = self._wh
        torque = self.w.d_motor * (command - wh["omega"])
        self.max_pen = max(self.max_pen, float(-wh["gap"].min()))
        if s.t > 0:  # contact forces exist from the first step on
            self.lifted += int(np.sum(wh["normal"] < CONTACT_FLOOR))
            self.samples += 6
        rec = {
            "t": s.t,
            "position": [float(x) for x in s.q[:3]],
            "orientation": [float(x) for x in self.w.rotation(s.q).as_quat()],
            "wheels": {
                "omega": _floats(wh["omega"]),
                "traction": _floats(wh["traction"]),
                "normal": _floats(wh["normal"]),
                "torque": _floats(torque),
                "command": _floats(command),
                "contact": [_floats(c) for c in wh["contact"]],
            },
        }
        self.records.append(rec)
        self._last_state = s
        return rec

    def sample(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Between control steps: motor work (rectangle rule) and vertical speed."""
        w = self.w
        omega = v[w.wheel_idx]
        self.work += float(np.dot(w.d_motor * (w.commands - omega), omega)) * w.h * SAMPLE_EVERY
        self.max_vz = max(self.max_vz, abs(float(v[2])))

    @property
    def normals(self) -> np.ndarray:
        return self._wh["normal"]

    def _energy(self, s: TreeState) -> float:
        """Potential + kinetic energy (J): the whole mass at the chassis' speed and height,
        the wheels' spin; chassis rotation and leg motion are small and left out."""
        w = self.w
        v2 = float(np.sum(s.v[:3] ** 2))
        spin = 0.5 * self.cfg.rover.wheel_inertia * float(np.sum(s.v[w.wheel_idx] ** 2))
        return w.mass * G * float(s.q[2]) + 0.5 * w.mass * v2 + spin

    # -- end of run ---------------------------------------------------------------------
    def summary(self, ok: bool, evaluator: PathEvaluator) -> dict[str, Any]:
        recs = self.records
        t_end = recs[-1]["t"] if recs else 0.0
        pos = np.array([r["position"] for r in recs]) if recs else np.zeros((0, 3))
        sim_f = self._objectives(pos, evaluator)
        t = np.array([r["t"] for r in recs]) if recs else np.zeros(0)
        yaw = (
            Rotation.from_quat([r["orientation"] for r in recs]).as_euler("ZYX")[:, 0]
            if recs
            else np.zeros(0)
        )
        model_f, model_parts = evaluator.evaluate_poses(pos, yaw, t)
        agree = {n: (sim_f[n] - model_f[n]) / max(abs(model_f[n]), 1e-9) for n in OBJECTIVE_NAMES}
        e_end = self._energy(self._last_state) if self._last_state is not None else 0.0
        e0 = self.energy_start or 0.0
        dissipated = self.work - (e_end - e0)
        final = float(np.linalg.norm(pos[-1, :2] - self.goal)) if recs else math.inf
        if self.arrived is not None:
            ended = "reached the goal"
        elif self.stopped is not None:
            ended = self.stopped
        else:
            ended = "time budget used up"
        return {
            "reached": self.arrived is not None,
            "passed": self.arrived is not None,  # the runner's verdict of a verification
            **(
                {}
                if self.arrived is not None
                else {"reason": f"the rover did not reach the goal ({ended}, {final:.2f} m short)"}
            ),
            "ended": ended,
            "time": float(self.arrived if self.arrived is not None else t_end),
            "final_distance": final,
            "solver_ok": ok,
            "objectives": sim_f,
            "f3_parts": self._f3_parts(evaluator),
            "quasi_static_on_track": model_f,
            "quasi_static_f3_parts": model_parts,
            "path_length": sim_f["f4"],
            "path_length_xy": float(np.sum(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1))),
            "relative_difference": agree,
            "physics": {
                "max_penetration": self.max_pen,
                "max_vertical_speed": self.max_vz,
                "wheel_off_ground_share": self.lifted / max(self.samples, 1),
                "motor_work": self.work,
                "energy_gain": e_end - e0,
                "dissipated": dissipated,
                "max_torque": max(
                    (max(abs(x) for x in r["wheels"]["torque"]) for r in recs), default=0.0
                ),
            },
            "model": {  # wall time stays out: result.json is the same for the same seed
                "sim_s": t_end,
                "triangles": len(self.w.mesh.triangles),
                "step": self.w.h,
            },
        }

    def _f3_parts(self, evaluator: PathEvaluator) -> dict[str, float]:
        """f3 of the drive split as the model's (`quasistatic.turning_power`): the sides'
        opposite drives (turning) and the rest (terrain), J."""
        if len(self.records) < 2:
            return {"terrain": 0.0, "turning": 0.0}
        st = evaluator.statics
        tau = np.array([r["wheels"]["torque"] for r in self.records[1:]])
        total = float(st.power_coeff * np.sum((tau / st.radius) ** 2) * self.dt)
        turning = float(st.power_coeff * np.sum(turning_power(tau / st.radius)) * self.dt)
        return {"terrain": total - turning, "turning": turning}

    def _objectives(self, pos: np.ndarray, evaluator: PathEvaluator) -> dict[str, float]:
        """f1..f4 from the drive: per control step, weights are the 3D distance the chassis
        moved (f1, f2, f4) and the time step (f3)."""
        if len(pos) < 2:
            return {n: 0.0 for n in OBJECTIVE_NAMES}
        ds = np.linalg.norm(np.diff(pos, axis=0), axis=1)
        wh = [r["wheels"] for r in self.records[1:]]
        omega = np.array([w["omega"] for w in wh])
        T = np.array([w["traction"] for w in wh])
        N = np.array([w["normal"] for w in wh])
        tau = np.array([w["torque"] for w in wh])
        st = evaluator.statics
        floor = UNLOADED * st.mass * G
        moving = np.abs(omega).max(axis=1) > 1e-3
        f1 = float(np.sum(ds[moving] * wheel_ratio(omega[moving])))
        f2 = float(np.sum(ds * np.max(np.abs(T) / np.maximum(N, floor), axis=1)))
        f3 = float(st.power_coeff * np.sum((tau / st.radius) ** 2) * self.dt)
        return {"f1": f1, "f2": f2, "f3": f3, "f4": float(ds.sum())}


def _floats(a: np.ndarray) -> list[float]:
    return [float(x) for x in a]
