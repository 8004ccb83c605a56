"""The mission supervisor: phases, tasks and measurements of one swarm run in Exudyn.

Capture (lecture 20): ``approach`` (each robot drives to its place on the expanded boundary,
the object boundary offset by ``placement.margin``, tracking the moving object), then
``close_in`` (all press onto their contact places), ``captured`` once every robot has touched
for ``capture.hold_s`` (the object's own drive is switched off).

Push: every ``push.decision_s`` a small GA (`push_ga`) picks the active robots; active
robots push along their inward normals, passive ones keep ``push.passive_gap`` off the object.
When no active set pushes towards the goal (gain below ``push.min_gain``) the phase becomes
``reposition``: two robots move along the expanded boundary to the best pushing pair of
places for the current direction, then close in again. ``at_goal`` ends the run.

The supervisor gives each robot a task; the controller (replaceable, see
`sim.kinds.swarm.planning`) turns tasks into wheel speeds. The supervisor measures everything that
the reports need at every control step: poses, wheel speeds, gaps and penetrations, energy.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from sim.core.polygon import Outline
from sim.core.transforms import rot, to_world, wrap
from sim.kinds.swarm.config import SwarmBase
from sim.kinds.swarm.diffdrive import DiffDrive
from sim.kinds.swarm.motion import PathMotion, orbit
from sim.kinds.swarm.placement import candidates
from sim.kinds.swarm.planning import ProjectiveController
from sim.kinds.swarm.push_ga import choose_active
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


@dataclass
class _Push:
    active: np.ndarray
    next_decision: float = 0.0
    decisions: int = 0
    repositions: int = 0
    movers: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    start_time: float | None = None
    end_time: float | None = None
    turning: bool = False  # turning in place at the goal (only the heading is left)


#: |sum F| (unit pushes) allowed while the object turns in place at the goal
TURN_IN_PLACE_FORCE = 0.5
#: bound of |sum M| / size for the robots that turn the object in place (only its sign counts)
TURN_MAX_MOMENT = 1e3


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


def distance_to_path(p: np.ndarray, path: np.ndarray) -> float:
    """Distance from p to a polyline (or to its only point)."""
    if len(path) == 1:
        return float(np.linalg.norm(p - path[0]))
    a, b = path[:-1], path[1:]
    d = b - a
    s = np.clip(np.sum((p - a) * d, axis=1) / np.maximum(np.sum(d * d, axis=1), 1e-300), 0, 1)
    return float(np.min(np.linalg.norm(a + s[:, None] * d - p, axis=1)))


def obstacle_motion(ob) -> PathMotion:
    """An obstacle's prescribed motion: its circle, or its waypoint loop."""
    if ob.waypoints is not None:
        return PathMotion(
            "waypoints",
            np.asarray(ob.center, float),
            points=ob.waypoints,
            speed=abs(ob.speed),
            loop=True,
        )
    return orbit(np.asarray(ob.center), ob.orbit, ob.speed, ob.phase)


def object_motion(config: SwarmBase) -> PathMotion:
    tr = config.object.trajectory
    start = np.asarray(config.object.start[:2], float)
    kw = tr.model_dump(exclude={"type"})
    return PathMotion(tr.type, start, **kw)


class Mission:
    """One run: capture, push, or capture then push."""

    def __init__(
        self,
        config: SwarmBase,
        places: Places,
        mode: str,
        rng: np.random.Generator,
        controller: Any = None,
        starts: np.ndarray | None = None,
        on_record: Callable[[dict[str, Any]], None] | None = None,
    ):
        self.cfg = config
        self.on_record = on_record  # each state record as it is made (live streaming)
        self.mode = mode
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
        o_pose = np.asarray(config.object.start, float)
        if mode == "push":
            # start captured: every robot touching its place, facing along the inward normal
            c = to_world(o_pose, places.centres(self.r))
            nw = places.normals @ rot(float(o_pose[2])).T
            heading = np.arctan2(nw[:, 1], nw[:, 0])
            starts = np.column_stack([c, heading])
        else:
            pool = scatter_starts(config, rng) if starts is None else np.asarray(starts, float)
            if config.robots.start is not None and starts is None:
                pool = np.asarray(config.robots.start, float)
            standby = to_world(o_pose, places.centres(self.r, config.placement.margin))
            cost = np.linalg.norm(pool[:, None, :2] - standby[None], axis=-1)
            rows, cols = linear_sum_assignment(cost)
            starts = np.zeros((n, 3))
            starts[cols] = pool[rows]
        self.starts = starts
        obstacles = [Obstacle(ob.radius, ob.mass, obstacle_motion(ob)) for ob in config.obstacles]
        self.obstacle_radii = np.array([ob.radius for ob in config.obstacles])
        extent = 0.5 * max(config.arena.width, config.arena.height) + 1.0
        self.world = World(
            self.vertices,
            config.object,
            object_motion(config),
            self.drive,
            starts,
            obstacles,
            config.sim,
            extent,
        )
        self.phase = "push" if mode == "push" else "approach"
        self.goal = np.asarray(config.goal.position, float) if hasattr(config, "goal") else None
        self.records: list[dict[str, Any]] = []
        self.events: list[tuple[float, str]] = []
        self.capture_time: float | None = None
        self.contact_since: float | None = None
        self.done_time: float | None = None
        self.energy = 0.0
        self.max_pen = {"robot_object": 0.0, "robot_robot": 0.0, "robot_obstacle": 0.0}
        self.min_obstacle_gap = math.inf
        self.push = _Push(active=np.zeros(n, bool))
        self.active_log: list[dict[str, Any]] = []
        self.distance_log: list[list[float]] = []
        self.cands = candidates(self.vertices, config.placement, self.r)
        self.step = 0
        self.wheels = np.zeros((n, 2))

    # ------------------------------------------------------------------------------------
    def run(self) -> MissionResult:
        sim = self.cfg.sim
        ok = self.world.run(sim.duration, self._control, on_sample=self._gaps)
        t_end = self.records[-1]["t"] if self.records else 0.0
        return MissionResult(self.records, self.events, self._summary(ok, t_end), t_end)

    def _event(self, t: float, text: str) -> None:
        self.events.append((t, text))

    def _control(self, s: WorldState) -> bool:
        t = s.t
        self.world.drive_object(t, s.object)
        if len(self.obstacle_radii):
            self.world.drive_obstacles(t, s.obstacles)
        gaps = self._gaps(s)
        self._supervise(s, gaps)
        tasks = self._tasks(s)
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
        `sim.kinds.swarm.diffdrive`, state held over the step)."""
        dt = self.world.dt
        for i in range(self.n):
            v, yaw = self.drive.body_speeds(*self.wheels[i])
            th = s.robots[i, 2]
            vc = np.array([v * math.cos(th), v * math.sin(th)])
            f = self.drive.c_lin * (vc - s.robots_v[i, :2])
            m = self.drive.c_rot * (yaw - s.robots_v[i, 2])
            p = float(f @ s.robots_v[i, :2] + m * s.robots_v[i, 2])
            self.energy += max(p, 0.0) * dt

    # -- phases ----------------------------------------------------------------------------
    def _supervise(self, s: WorldState, gaps: np.ndarray) -> None:
        t = s.t
        cap = self.cfg.capture
        if self.phase == "approach":
            standby = self._world_places(s, self.cfg.placement.margin)
            err = np.linalg.norm(s.robots[:, :2] - standby, axis=1)
            if np.all(err < cap.place_tol) or t >= cap.approach_timeout:
                why = "all on the expanded boundary" if np.all(err < cap.place_tol) else "timeout"
                self.phase = "close_in"
                self._event(t, f"close in ({why})")
        elif self.phase == "close_in":
            if np.all(gaps < cap.contact_tol):
                if self.contact_since is None:
                    self.contact_since = t
                if t - self.contact_since >= cap.hold_s - 1e-9:
                    self.capture_time = t
                    self.world.release_object()
                    self.phase = "captured"
                    self._event(t, f"captured at t = {t:.2f} s")
                    if self.mode == "capture":
                        self.done_time = t
                    else:
                        self.phase = "push"
                        self.push.next_decision = t
            else:
                self.contact_since = None
        if self.phase in ("push", "reposition") and self.goal is not None:
            self._supervise_push(s, gaps)

    def _supervise_push(self, s: WorldState, gaps: np.ndarray) -> None:
        t = s.t
        pc = self.cfg.push
        if self.push.start_time is None:
            self.push.start_time = t
        dist = float(np.linalg.norm(self.goal - s.object[:2]))
        turn = self._heading_error(float(s.object[2]))
        reach = self.cfg.goal.tolerance
        # turning in place near the goal, with a margin so the turn may drift a little
        in_place = dist <= (2.0 * reach if self.push.turning else reach)
        self.push.turning = in_place and abs(turn) > self.cfg.goal.heading_tol
        if dist <= reach and abs(turn) <= self.cfg.goal.heading_tol:
            self.phase = "at_goal"
            self.push.end_time = t
            self.push.active[:] = False
            self.done_time = t
            extra = "" if self.cfg.goal.heading is None else f", heading error {turn:+.3f} rad"
            self._event(t, f"at the goal (distance {dist:.3f} m{extra})")
            return
        if self.phase == "reposition":
            movers = self.push.movers
            cap = self.cfg.capture
            err = np.linalg.norm(s.robots[:, :2] - self._world_places(s, 0.0), axis=1)
            near = (1.0 if self.push.turning else 0.5) * cap.place_tol  # a turning place moves
            if np.all(gaps[movers] < cap.contact_tol) and np.all(err[movers] < near):
                self.phase = "push"
                self.push.next_decision = t
                self._event(t, "repositioned")
            else:
                return
        if t + 1e-9 < self.push.next_decision:
            return
        self.push.next_decision = t + pc.decision_s
        D, F, M = self._push_terms(s)
        target, band = 0.0, pc.moment_tol  # net moment within target +- band
        if self.push.turning:
            # translate first, then turn in place: a couple of robots, little net force, a
            # moment of the right sign of at least turn_moment (the push speed slows the turn
            # near the heading)
            D = np.zeros(2)
            target = math.copysign(0.5 * (pc.turn_moment + TURN_MAX_MOMENT), turn)
            band = 0.5 * (TURN_MAX_MOMENT - pc.turn_moment)
        seed = (self.seed * 7919 + self.push.decisions) % (2**32)
        choice = choose_active(
            D,
            F,
            M,
            band,
            population=pc.population,
            generations=pc.generations,
            seed=seed,
            moment_target=target,
            max_force=TURN_IN_PLACE_FORCE if self.push.turning else None,
        )
        self.push.decisions += 1
        if choice.feasible and (choice.gain >= pc.min_gain or self.push.turning):
            self.push.active = choice.active.copy()
        else:
            self._reposition(s, D, turn=float(np.sign(turn)) if self.push.turning else 0.0)

    def _heading_summary(self, last: dict[str, Any] | None) -> dict[str, float]:
        if self.cfg.goal.heading is None or not last:
            return {}
        return {"heading_error": self._heading_error(last["object"]["pose"][2])}

    def _heading_error(self, theta: float) -> float:
        """Goal heading minus the object's heading theta, wrapped (0 without a goal heading)."""
        heading = self.cfg.goal.heading
        return 0.0 if heading is None else float(wrap(heading - theta))

    def _push_terms(self, s: WorldState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.goal - s.object[:2]
        D = d / max(float(np.linalg.norm(d)), 1e-12)
        F = self.places.normals @ rot(float(s.object[2])).T
        M = (
            self.places.points[:, 0] * self.places.normals[:, 1]
            - self.places.points[:, 1] * self.places.normals[:, 0]
        ) / self.scale
        return D, F, M

    def _reposition(self, s: WorldState, D: np.ndarray, turn: float = 0.0) -> None:
        """Move the two robots nearest (along the boundary) to the best pushing pair of places
        for direction D: largest D . (n_a + n_b) with a small net moment, robots fitting; or,
        to turn in place (`turn` = +-1), the pair with the largest moment of that sign whose
        net force is small (a couple)."""
        th = float(s.object[2])
        D_loc = rot(th).T @ D
        P, N = self.cands.points, self.cands.normals
        gain = N @ D_loc
        m = (P[:, 0] * N[:, 1] - P[:, 1] * N[:, 0]) / self.scale
        C = P - N * self.r
        ia, ib = np.triu_indices(len(P), 1)
        min_gap = 2 * self.r + self.cfg.placement.clearance
        fits = np.linalg.norm(C[ia] - C[ib], axis=1) >= min_gap
        if turn:
            net = np.linalg.norm(N[ia] + N[ib], axis=1)
            ok = fits & (net <= TURN_IN_PLACE_FORCE)
            score = np.where(ok, turn * (m[ia] + m[ib]), -np.inf)
        else:
            ok = fits & (np.abs(m[ia] + m[ib]) <= self.cfg.push.moment_tol)
            score = np.where(ok, gain[ia] + gain[ib], -np.inf)
        best = int(np.argmax(score))
        new = np.array([ia[best], ib[best]])
        cur = self.places.centres(self.r)
        cost = np.linalg.norm(cur[:, None] - C[new][None], axis=-1)
        rows, cols = linear_sum_assignment(cost)
        movers = np.zeros(self.n, bool)
        pts, nrm = self.places.points.copy(), self.places.normals.copy()
        for r_, c_ in zip(rows, cols, strict=True):
            pts[r_], nrm[r_] = P[new[c_]], N[new[c_]]
            movers[r_] = True
        # robots staying whose place now clashes with a new one move to the nearest free place
        for i in np.flatnonzero(~movers):
            taken = pts[movers] - nrm[movers] * self.r
            ci = pts[i] - nrm[i] * self.r
            if np.min(np.linalg.norm(taken - ci, axis=1)) < min_gap:
                others = np.delete(np.arange(self.n), i)
                occ = pts[others] - nrm[others] * self.r
                free = np.min(np.linalg.norm(C[:, None] - occ[None], axis=-1), axis=1) >= min_gap
                if free.any():
                    j = int(np.argmin(np.where(free, np.linalg.norm(C - ci, axis=1), np.inf)))
                    pts[i], nrm[i] = P[j], N[j]
                    movers[i] = True
        self.places = Places(pts, nrm)
        self.push.movers = movers
        self.push.active[:] = False
        self.push.repositions += 1
        self.phase = "reposition"
        self._event(s.t, f"reposition robots {np.flatnonzero(movers).tolist()}")

    # -- tasks -----------------------------------------------------------------------------
    def _world_places(self, s: WorldState, offset: float) -> np.ndarray:
        return to_world(s.object, self.places.centres(self.r, offset))

    def _tasks(self, s: WorldState) -> list[dict[str, Any]]:
        cap = self.cfg.capture
        pc = getattr(self.cfg, "push", None)
        margin = self.cfg.placement.margin
        phase = self.phase
        R = rot(float(s.object[2]))
        normals_w = self.places.normals @ R.T
        standby = self._world_places(s, margin)
        pressed = self._world_places(s, -cap.press)
        touching = self._world_places(s, 0.0)
        passive = self._world_places(s, pc.passive_gap) if pc is not None else touching
        tasks: list[dict[str, Any]] = []
        for i in range(self.n):
            if phase == "approach":
                tasks.append(self._task("go", standby[i], s))
            elif phase in ("close_in", "captured"):
                tasks.append(self._task("press", pressed[i], s, speed=cap.close_speed))
            elif phase == "push":
                if self.push.active[i]:
                    t = self._task("push", touching[i], s, speed=self._push_speed(s))
                    t["direction"] = [float(v) for v in normals_w[i]]
                    tasks.append(t)
                else:
                    tasks.append(self._task("hold", passive[i], s))
            elif phase == "reposition":
                if self.push.movers[i]:
                    here = np.linalg.norm(s.robots[i, :2] - standby[i])
                    local = (s.robots[i, :2] - s.object[:2]) @ R
                    out = self.outline.signed_distance(local[None])[0] - self.r
                    # closing in only from the own standby place, else round the object
                    if here < cap.place_tol or (out < margin and self._facing(s, i)):
                        tasks.append(self._task("press", pressed[i], s, speed=cap.close_speed))
                    else:
                        tasks.append(self._task("go", standby[i], s))
                else:
                    tasks.append(self._task("hold", passive[i], s))
            else:
                tasks.append(self._task("stop", s.robots[i, :2], s))
        return tasks

    def _facing(self, s: WorldState, i: int) -> bool:
        """Whether robot i is already in front of its new place (within the place's normal
        strip), so that it can close in straight."""
        c = self._world_places(s, 0.0)[i]
        n = self.places.normals[i] @ rot(float(s.object[2])).T
        rel = s.robots[i, :2] - c
        along = -float(rel @ n)
        lateral = abs(float(rel[0] * n[1] - rel[1] * n[0]))
        return along > -1e-3 and lateral < 0.5 * self.cfg.capture.place_tol

    def _push_speed(self, s: WorldState) -> float:
        """Full push speed far from the goal, slowing within half a metre (or within half a
        radian of the goal heading when turning in place), but never below the speed at which
        one robot's drive force just overcomes the ground friction."""
        dist = float(np.linalg.norm(self.goal - s.object[:2]))
        v = self.cfg.push.push_speed
        v_min = min(v, self.world.friction_force / self.drive.c_lin + 0.05)
        if dist <= self.cfg.goal.tolerance:  # turning in place: the heading sets the pace
            turn = abs(self._heading_error(float(s.object[2])))
            return max(v * float(np.clip(turn / 0.5, 0.0, 1.0)), v_min)
        return max(v * float(np.clip(dist / 0.5, 0.0, 1.0)), v_min)

    def _task(self, mode: str, target: np.ndarray, s: WorldState, speed: float = 0.0) -> dict:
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
                    "active": bool(self.push.active[i]) if self.phase == "push" else False,
                    "gap": float(gaps[i]),
                }
                for i, rid in enumerate(self.ids)
            ],
            "obstacles": [
                {"position": [float(v) for v in s.obstacles[j]], "radius": float(r)}
                for j, r in enumerate(self.obstacle_radii)
            ],
            "places": [[float(v) for v in c] for c in self._world_places(s, 0.0)],
            "energy": self.energy,
        }
        if self.goal is not None:
            rec["distance_to_goal"] = float(np.linalg.norm(self.goal - s.object[:2]))
            active = [i for i in range(self.n) if rec["robots"][i]["active"]]
            rec["active_set"] = int(sum(1 << i for i in active))  # bit i: robot r<i> pushes
            if not self.active_log or self.active_log[-1]["active"] != active:
                self.active_log.append({"t": s.t, "active": active})
            if self.step % round(1.0 / self.world.dt) == 0:
                self.distance_log.append([s.t, rec["distance_to_goal"]])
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
        if self.mode == "capture":
            out["captured"] = self.capture_time is not None
        if len(self.obstacle_radii):
            out["min_obstacle_gap"] = float(self.min_obstacle_gap)
        if self.goal is not None:
            last = self.records[-1] if self.records else None
            dist = last["distance_to_goal"] if last else math.inf
            reached = self.push.end_time is not None
            t0 = self.push.start_time
            out |= {
                "reached": reached,
                "final_distance": float(dist),
                "goal_tolerance": self.cfg.goal.tolerance,
                **(
                    {
                        "heading_error": float(
                            wrap(self.cfg.goal.heading - last["object"]["pose"][2])
                        )
                    }
                    if self.cfg.goal.heading is not None and last
                    else {}
                ),
                "push_time": (self.push.end_time - t0) if reached and t0 is not None else None,
                "total_time": self.push.end_time if reached else t_end,
                "decisions": self.push.decisions,
                "repositions": self.push.repositions,
                "active_sets": self.active_log,
                "distance_to_goal": self.distance_log + ([[t_end, float(dist)]] if last else []),
            }
        return out
