"""The robots' built-in control law: task tracking plus projective path planning (lecture 20).

A controller is any callable ``controller(step, t, obs) -> {robot_id: [w1, w2]}`` (wheel speeds,
rad/s, left and right). ``obs`` is plain JSON (so it can travel over Zenoh for lock-step
co-simulation): the robots' poses, velocities and tasks, the object and the obstacles, see
`sim.kinds.swarm.mission.Mission.observation`. The tasks (where to go, press or push) come from the
mission supervisor; the controller only decides how to drive.

Projective path planning: each robot's image is projected ``horizon_steps`` control steps ahead
along its desired velocity and checked against the images of the other robots and of the
obstacles, projected with their current velocities. On a predicted collision (images closer
than the sum of radii plus a clearance, and closing in), the desired velocity is turned left or
right by increasing angles; of the free ones the one whose projected end stays nearest the
straight path to the target is taken (right first on a tie, so two robots meeting head on both
give way to their right). If none is free the robot waits.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.core.polygon import Outline
from sim.core.transforms import rot
from sim.kinds.swarm.config import PlanningConfig
from sim.kinds.swarm.diffdrive import DiffDrive

Controller = Any  # Callable[[int, float, dict], dict[str, list[float]]]

#: position gain of the tracking law, 1/s
KP = 2.0
#: fraction of the top speed used for travel
TRAVEL = 0.9


class ProjectiveController:
    """The default controller; with ``avoid=False`` it is a plain go-to-goal law."""

    def __init__(
        self,
        drive: DiffDrive,
        planning: PlanningConfig,
        vertices: np.ndarray,
        avoid: bool | None = None,
    ):
        self.drive = drive
        self.planning = planning
        self.vertices = vertices
        self.avoid = planning.projective if avoid is None else avoid
        self.circumradius = float(np.max(np.linalg.norm(vertices, axis=1)))
        self.outline = Outline(vertices)
        self._s = np.linspace(0.0, 1.0, 12)[:-1, None]
        self.sidesteps = [s * math.radians(a) for a in planning.sidestep_deg for s in (-1.0, 1.0)]
        self.avoidances = 0

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, list[float]]:
        robots = obs["robots"]
        ids = list(robots)
        P = np.array([robots[i]["pose"] for i in ids], float).reshape(-1, 3)
        V = np.array([robots[i]["velocity"] for i in ids], float).reshape(-1, 3)
        obj = obs["object"]
        o_pose = np.asarray(obj["pose"], float)
        obstacles = obs.get("obstacles", [])
        OP = np.array([o["position"] for o in obstacles], float).reshape(-1, 2)
        OV = np.array([o.get("velocity", [0.0, 0.0]) for o in obstacles], float).reshape(-1, 2)
        OR = np.array([o["radius"] for o in obstacles], float)
        dt = float(obs["dt"])
        # the moving object's pose a horizon ahead: a way that is free now may not stay free
        o_vel = np.asarray(obj.get("velocity", (0.0, 0.0, 0.0)), float)
        o_ahead = o_pose + self.planning.horizon_steps * dt * o_vel
        out: dict[str, list[float]] = {}
        for k, rid in enumerate(ids):
            task = robots[rid]["task"]
            vd = self._desired(P[k], task, o_pose, o_ahead)
            if self.avoid and task["mode"] == "go":
                others = np.delete(np.arange(len(ids)), k)
                vd = self._project(
                    P[k, :2], vd, task, P[others, :2], V[others, :2], OP, OV, OR, dt, o_pose, o_vel
                )
            w1, w2 = self.drive.track(float(P[k, 2]), vd)
            out[rid] = [w1, w2]
        return out

    # -- desired world velocity per task ---------------------------------------------------
    def _desired(
        self, pose: np.ndarray, task: dict[str, Any], o_pose: np.ndarray, o_ahead: np.ndarray
    ) -> np.ndarray:
        mode = task["mode"]
        if mode == "stop":
            return np.zeros(2)
        p = pose[:2]
        target = np.asarray(task["target"], float)
        tv = np.asarray(task.get("target_velocity", (0.0, 0.0)), float)
        vmax = TRAVEL * self.drive.max_speed
        if mode == "push":
            d = np.asarray(task["direction"], float)
            err = target - p
            lateral = err - np.dot(err, d) * d
            return _clip(float(task["speed"]) * d + KP * lateral, vmax)
        if mode == "press":
            rel = _clip(KP * (target - p), float(task["speed"]))
            return _clip(tv + rel, vmax)
        vd = tv + _clip(KP * (target - p), vmax)
        if mode == "go" and (self._blocked(p, target, o_pose) or self._blocked(p, target, o_ahead)):
            vd = self._around(p, target, o_pose, tv, vmax)
        return _clip(vd, vmax)

    def _blocked(self, p: np.ndarray, target: np.ndarray, o_pose: np.ndarray) -> bool:
        """Whether the straight way to the target runs into the object (robot disc inflated)."""
        reach = self.drive.radius + self.planning.clearance
        # far from the object's circumcircle nothing can block
        c = o_pose[:2]
        seg = target - p
        L2 = float(seg @ seg)
        u = 0.0 if L2 < 1e-12 else min(max(float((c - p) @ seg) / L2, 0.0), 1.0)
        if float(np.linalg.norm(p + u * seg - c)) > self.circumradius + reach:
            return False
        local = (p + self._s * seg - c) @ rot(float(o_pose[2]))
        return bool(np.any(self.outline.signed_distance(local) < reach))

    def _around(
        self, p: np.ndarray, target: np.ndarray, o_pose: np.ndarray, tv: np.ndarray, vmax: float
    ) -> np.ndarray:
        """Circle the object on the shorter side, at a safe radius, towards the target's
        bearing; then the straight way opens."""
        c = o_pose[:2]
        e = p - c
        rho = max(float(np.linalg.norm(e)), 1e-9)
        e /= rho
        phi_p = math.atan2(e[1], e[0])
        phi_t = math.atan2(target[1] - c[1], target[0] - c[0])
        side = 1.0 if (phi_t - phi_p + math.pi) % (2 * math.pi) - math.pi > 0 else -1.0
        tangent = side * np.array([-e[1], e[0]])
        r_safe = self.circumradius + self.drive.radius + 2 * self.planning.clearance
        return tv + vmax * tangent + KP * (r_safe - rho) * e

    # -- projective path planning ------------------------------------------------------------
    def _project(
        self,
        p: np.ndarray,
        vd: np.ndarray,
        task: dict[str, Any],
        RP: np.ndarray,
        RV: np.ndarray,
        OP: np.ndarray,
        OV: np.ndarray,
        OR: np.ndarray,
        dt: float,
        o_pose: np.ndarray,
        o_vel: np.ndarray,
    ) -> np.ndarray:
        H = self.planning.horizon_steps
        j = dt * np.arange(1, H + 1)[:, None, None]  # (H, 1, 1)
        r, c = self.drive.radius, self.planning.clearance
        centres = np.concatenate([RP, OP])  # (m, 2)
        vels = np.concatenate([RV, OV])
        radii = np.concatenate([np.full(len(RP), r), OR]) + r + c
        future = centres[None] + j * vels[None]  # (H, m, 2)
        now = np.linalg.norm(centres - p, axis=1)
        # the object's projected images too (its outline moved along its velocity)
        o_c = o_pose[:2] + j[:, 0, :] * o_vel[:2]  # (H, 2)
        o_th = o_pose[2] + j[:, 0, 0] * o_vel[2]  # (H,)
        cos, sin = np.cos(o_th), np.sin(o_th)
        reach = r + 0.5 * c
        rel0 = (p - o_pose[:2]) @ rot(float(o_pose[2]))
        o_now = float(self.outline.signed_distance(rel0[None])[0])

        def collides(v: np.ndarray) -> bool:
            img = p + j[:, :, 0] * v  # (H, 2)
            d = np.linalg.norm(future - img[:, None, :], axis=-1)  # (H, m)
            if np.any((d < radii) & (d < now[None] - 1e-9)):
                return True
            rel = img - o_c
            local = np.column_stack(
                [cos * rel[:, 0] + sin * rel[:, 1], -sin * rel[:, 0] + cos * rel[:, 1]]
            )
            sd = self.outline.signed_distance(local)
            return bool(np.any((sd < reach) & (sd < o_now - 1e-9)))

        def margin(v: np.ndarray) -> float:
            """Least predicted clearance over the horizon (negative: a collision)."""
            img = p + j[:, :, 0] * v
            d = np.linalg.norm(future - img[:, None, :], axis=-1) - radii[None]
            rel = img - o_c
            local = np.column_stack(
                [cos * rel[:, 0] + sin * rel[:, 1], -sin * rel[:, 0] + cos * rel[:, 1]]
            )
            sd = self.outline.signed_distance(local) - reach
            return float(min(d.min(initial=np.inf), sd.min()))

        if not collides(vd):
            return vd
        self.avoidances += 1
        target = np.asarray(task["target"], float)
        path = target - p
        L = float(np.linalg.norm(path))
        u = path / L if L > 1e-9 else vd / max(float(np.linalg.norm(vd)), 1e-9)
        best, best_cost = np.zeros(2), math.inf
        for scale in (1.0, 0.5):
            for k, ang in enumerate(self.sidesteps):
                v = scale * (rot(ang) @ vd)
                if collides(v):
                    continue
                end = p + H * dt * v
                off = end - p
                cost = abs(off[0] * u[1] - off[1] * u[0]) + 1e-6 * k  # distance from the path
                if cost < best_cost:
                    best, best_cost = v, cost
            if best_cost < math.inf:
                break
        if best_cost == math.inf:
            # boxed in: standing still lets a moving obstacle run into the robot, so take
            # whichever way (back included) keeps the largest predicted clearance
            speed = max(float(np.linalg.norm(vd)), 0.5 * TRAVEL * self.drive.max_speed)
            heading = vd / max(float(np.linalg.norm(vd)), 1e-9) if np.any(vd) else u
            options = [np.zeros(2)] + [
                speed * (rot(a) @ heading) for a in np.linspace(-math.pi, math.pi, 16, False)
            ]
            best = max(options, key=margin)
        return best


def _clip(v: np.ndarray, vmax: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v * (vmax / n) if n > vmax else v
