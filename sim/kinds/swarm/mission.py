"""The mission: one swarm run in Exudyn, its stages, tasks and measurements.

A mission runs its stages in order (`capture.Capture`, `push.Push`, or both; the kind picks
them). The current stage supervises the phase and gives each robot a task; the controller
(replaceable, see `planning`) turns tasks into wheel speeds. The mission measures everything
the reports need at every control step: poses, wheel speeds, gaps and penetrations, energy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy.optimize import linear_sum_assignment

from sim.core.polygon import Outline
from sim.core.transforms import rot, to_world
from sim.kinds.swarm.config import SwarmBase
from sim.kinds.swarm.diffdrive import DiffDrive
from sim.kinds.swarm.motion import distance_to_path, object_motion, obstacle_motion
from sim.kinds.swarm.placement import candidates
from sim.kinds.swarm.planning import ProjectiveController
from sim.kinds.swarm.world import Obstacle, World, WorldState


@dataclass
class MissionResult:
    records: list[dict[str, Any]]
    events: list[tuple[float, str]]
    summary: dict[str, Any]
    duration: float


@dataclass
class Places:
    """Robot places in the object frame: contact points and inward normals (n, 2)."""

    points: np.ndarray
    normals: np.ndarray

    def centres(self, radius: float, offset: float = 0.0) -> np.ndarray:
        """Robot centres touching (offset 0), off the boundary (> 0) or pressed in (< 0)."""
        return self.points - self.normals * (radius + offset)


def scatter_starts(config: SwarmBase, rng: np.random.Generator) -> np.ndarray:
    """robots.max start poses on a ring about the object's start, clear of each other, of
    the obstacles' circles and of the arena walls (headings uniform)."""
    r = config.robots.radius
    lo, hi = config.robots.scatter_radius
    lo = max(lo, config.circumradius + 2 * r + config.placement.margin)
    hi = max(hi, lo)
    c0 = np.asarray(config.object.start[:2], float)
    out: list[np.ndarray] = []
    for _ in range(20000):
        if len(out) == config.robots.max:
            break
        a = rng.uniform(-math.pi, math.pi)
        rho = math.sqrt(rng.uniform(lo**2, hi**2))
        p = c0 + rho * np.array([math.cos(a), math.sin(a)])
        th = rng.uniform(-math.pi, math.pi)
        if not config.arena.contains(p, r):
            continue
        if any(np.linalg.norm(p - q[:2]) < 2 * r + 0.15 for q in out):
            continue
        if all(distance_to_path(p, ob.path()) >= ob.radius + r + 0.15 for ob in config.obstacles):
            out.append(np.array([p[0], p[1], th]))
    if len(out) < config.robots.max:
        raise ValueError("could not scatter the robots; widen robots.scatter_radius")
    return np.array(out)


class Mission:
    """One run: its stages in order, from the robots' start poses to done."""

    def __init__(
        self,
        config: SwarmBase,
        places: Places,
        stages: Sequence[StageFactory],
        rng: np.random.Generator,
        controller: Any = None,
        on_record: Callable[[dict[str, Any]], None] | None = None,
    ):
        self.cfg = config
        self.on_record = on_record  # each state record as it is made (live streaming)
        self.places = places
        self.drive = DiffDrive.from_config(config.robots)
        self.vertices = config.object.vertices
        self.outline = Outline(self.vertices)
        self.r = config.robots.radius
        self.scale = config.circumradius
        self.seed = int(config.seed)
        self.controller = controller or ProjectiveController(
            self.drive, config.planning, self.vertices
        )
        n = len(places.points)
        self.n = n
        self.ids = [f"r{i}" for i in range(n)]
        self.stages: list[Stage] = [make(self) for make in stages]
        self.stage_index = 0
        first = self.stages[0]
        self.starts = first.starts(self, rng)
        obstacles = [Obstacle(ob.radius, ob.mass, obstacle_motion(ob)) for ob in config.obstacles]
        self.obstacle_radii = np.array([ob.radius for ob in config.obstacles])
        extent = 0.5 * max(config.arena.width, config.arena.height) + 1.0
        self.world = World(
            self.vertices,
            config.object,
            object_motion(config),
            self.drive,
            self.starts,
            obstacles,
            config.sim,
            extent,
        )
        self.phase = first.first_phase
        self.records: list[dict[str, Any]] = []
        self.events: list[tuple[float, str]] = []
        self.capture_time: float | None = None
        self.done_time: float | None = None
        self.energy = 0.0
        self.max_pen = {"robot_object": 0.0, "robot_robot": 0.0, "robot_obstacle": 0.0}
        self.min_obstacle_gap = math.inf
        self.cands = candidates(self.vertices, config.placement, self.r)
        self.step = 0
        self.wheels = np.zeros((n, 2))

    def assigned_starts(self, rng: np.random.Generator) -> np.ndarray:
        """Given or scattered start poses, each robot assigned to its nearest standby place."""
        config = self.cfg
        pool = scatter_starts(config, rng)
        if config.robots.start is not None:
            pool = np.asarray(config.robots.start, float)
        o_pose = np.asarray(config.object.start, float)
        standby = to_world(o_pose, self.places.centres(self.r, config.placement.margin))
        cost = np.linalg.norm(pool[:, None, :2] - standby[None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        starts = np.zeros((self.n, 3))
        starts[cols] = pool[rows]
        return starts

    @property
    def stage(self) -> Stage:
        return self.stages[self.stage_index]

    def stage_done(self, t: float) -> None:
        """The current stage reached its end: the next one begins, or the mission is done."""
        if self.stage_index + 1 < len(self.stages):
            self.stage_index += 1
            self.stage.begin(self, t)
        else:
            self.done_time = t

    # ------------------------------------------------------------------------------------
    def run(self) -> MissionResult:
        sim = self.cfg.sim
        ok = self.world.run(sim.duration, self._control, on_sample=self._gaps)
        t_end = self.records[-1]["t"] if self.records else 0.0
        return MissionResult(self.records, self.events, self._summary(ok, t_end), t_end)

    def event(self, t: float, text: str) -> None:
        self.events.append((t, text))

    def _control(self, s: WorldState) -> bool:
        t = s.t
        self.world.drive_object(t, s.object)
        if len(self.obstacle_radii):
            self.world.drive_obstacles(t, s.obstacles)
        gaps = self._gaps(s)
        stage = self.stage
        stage.supervise(self, s, gaps)
        if self.stage is not stage:  # a new stage begins in the same step
            self.stage.supervise(self, s, gaps)
        tasks = self.stage.tasks(self, s)
        obs = self.observation(s, tasks)
        cmd = self.controller(self.step, t, obs)
        for i, rid in enumerate(self.ids):
            w1, w2 = cmd.get(rid, (0.0, 0.0))
            self.world.set_wheels(i, float(w1), float(w2), float(s.robots[i, 2]))
        self.wheels = self.world.commands.copy()
        self._energy(s)
        self._record(s, gaps)
        self.step += 1
        if self.done_time is not None and self.cfg.sim.stop_when_done:
            return t < self.done_time + self.cfg.sim.settle_s
        return True

    # -- measurements ----------------------------------------------------------------------
    def _gaps(self, s: WorldState) -> np.ndarray:
        """Gap of each robot disc to the object, m (< 0: penetration); updates maxima (also
        between control steps, every few integration steps: contacts peak fast)."""
        local = (s.robots[:, :2] - s.object[:2]) @ rot(float(s.object[2]))
        gaps = self.outline.signed_distance(local) - self.r
        self.max_pen["robot_object"] = max(self.max_pen["robot_object"], float(-gaps.min()))
        if self.n > 1:
            d = np.linalg.norm(s.robots[:, None, :2] - s.robots[None, :, :2], axis=-1)
            d[np.arange(self.n), np.arange(self.n)] = np.inf
            self.max_pen["robot_robot"] = max(self.max_pen["robot_robot"], 2 * self.r - d.min())
        if len(self.obstacle_radii):
            d = np.linalg.norm(s.robots[:, None, :2] - s.obstacles[None], axis=-1)
            g = d - self.r - self.obstacle_radii[None]
            self.min_obstacle_gap = min(self.min_obstacle_gap, float(g.min()))
            self.max_pen["robot_obstacle"] = max(self.max_pen["robot_obstacle"], float(-g.min()))
        return gaps

    def _energy(self, s: WorldState) -> None:
        """Positive mechanical work of the drives over the coming control step (drive law of
        `diffdrive`, state held over the step)."""
        dt = self.world.dt
        for i in range(self.n):
            v, yaw = self.drive.body_speeds(*self.wheels[i])
            th = s.robots[i, 2]
            vc = np.array([v * math.cos(th), v * math.sin(th)])
            f = self.drive.c_lin * (vc - s.robots_v[i, :2])
            m = self.drive.c_rot * (yaw - s.robots_v[i, 2])
            p = float(f @ s.robots_v[i, :2] + m * s.robots_v[i, 2])
            self.energy += max(p, 0.0) * dt

    # -- tasks -----------------------------------------------------------------------------
    def world_places(self, s: WorldState, offset: float) -> np.ndarray:
        """Robot centres at their places, `offset` off the boundary (< 0: pressed in), world."""
        return to_world(s.object, self.places.centres(self.r, offset))

    def task(self, mode: str, target: np.ndarray, s: WorldState, speed: float = 0.0) -> dict:
        """A robot's task: where to be, moving with the object there (rigid-body velocity)."""
        w = float(s.object_v[2])
        ax, ay = float(target[0] - s.object[0]), float(target[1] - s.object[1])
        tv = (float(s.object_v[0]) - w * ay, float(s.object_v[1]) + w * ax)
        return {
            "mode": mode,
            "target": [float(target[0]), float(target[1])],
            "target_velocity": [float(tv[0]), float(tv[1])],
            "speed": float(speed),
        }

    def observation(self, s: WorldState, tasks: list[dict[str, Any]]) -> dict[str, Any]:
        """What a controller sees at one control step (plain JSON)."""
        return {
            "t": s.t,
            "dt": self.world.dt,
            "phase": self.phase,
            "robots": {
                rid: {
                    "pose": [float(v) for v in s.robots[i]],
                    "velocity": [float(v) for v in s.robots_v[i]],
                    "radius": self.r,
                    "task": tasks[i],
                }
                for i, rid in enumerate(self.ids)
            },
            "object": {
                "pose": [float(v) for v in s.object],
                "velocity": [float(v) for v in s.object_v],
            },
            "obstacles": [
                {
                    "position": [float(v) for v in s.obstacles[j]],
                    "velocity": [float(v) for v in s.obstacles_v[j]],
                    "radius": float(self.obstacle_radii[j]),
                }
                for j in range(len(self.obstacle_radii))
            ],
        }

    # -- records -----------------------------------------------------------------------------
    def _record(self, s: WorldState, gaps: np.ndarray) -> None:
        rec: dict[str, Any] = {
            "t": s.t,
            "phase": self.phase,
            "object": {"pose": [float(v) for v in s.object]},
            "robots": [
                {
                    "id": rid,
                    "pose": [float(v) for v in s.robots[i]],
                    "wheel_speeds": [float(w) for w in self.wheels[i]],
                    "active": False,  # a pushing stage says which robots push
                    "gap": float(gaps[i]),
                }
                for i, rid in enumerate(self.ids)
            ],
            "obstacles": [
                {"position": [float(v) for v in s.obstacles[j]], "radius": float(r)}
                for j, r in enumerate(self.obstacle_radii)
            ],
            "places": [[float(v) for v in c] for c in self.world_places(s, 0.0)],
            "energy": self.energy,
        }
        for stage in self.stages:
            stage.record(self, s, rec)
        self.records.append(rec)
        if self.on_record is not None:
            self.on_record(rec)

    def _summary(self, ok: bool, t_end: float) -> dict[str, Any]:
        out: dict[str, Any] = {
            "solver_ok": ok,
            "sim_time": t_end,
            "robots": self.n,
            "captured": self.capture_time is not None,
            "capture_time": self.capture_time,
            "max_penetration": {k: float(v) for k, v in self.max_pen.items()},
            "avoidance_events": int(getattr(self.controller, "avoidances", 0)),
            **(
                {"lockstep": held}
                if (held := getattr(self.controller, "held", None)) is not None
                else {}
            ),
            "energy_J": float(self.energy),
            "events": [{"t": t, "event": e} for t, e in self.events],
        }
        if len(self.obstacle_radii):
            out["min_obstacle_gap"] = float(self.min_obstacle_gap)
        why = [] if ok else ["the Exudyn solver failed"]
        for stage in self.stages:
            out |= stage.summary(self, t_end)
            why += [w] if (w := stage.failure(self, t_end)) else []
        out["passed"] = not why
        if why:
            out["reason"] = "; ".join(why)
        return out


class Stage(Protocol):
    """One part of a mission (`capture.Capture`, `push.Push`)."""

    first_phase: str

    def starts(self, m: Mission, rng: np.random.Generator) -> np.ndarray:
        """The robots' start poses when the mission begins with this stage."""
        ...

    def begin(self, m: Mission, t: float) -> None:
        """The stage takes over from the previous one at time t."""
        ...

    def supervise(self, m: Mission, s: WorldState, gaps: np.ndarray) -> None: ...

    def tasks(self, m: Mission, s: WorldState) -> list[dict[str, Any]]: ...

    def record(self, m: Mission, s: WorldState, rec: dict[str, Any]) -> None:
        """Add the stage's fields to a state record."""
        ...

    def summary(self, m: Mission, t_end: float) -> dict[str, Any]:
        """The stage's figures for the mission summary."""
        ...

    def failure(self, m: Mission, t_end: float) -> str | None:
        """Why the stage failed its goal, in words and numbers; None when it met it."""
        ...


StageFactory = Callable[[Mission], Stage]
