"""The swarm kinds: the placement GA, and the mission in Exudyn (lecture 20).

`swarm_capture`: robots drive to their places on the expanded boundary around the moving
object, close in and hold it by contact alone. `push` starts from a captured configuration
(given places, `robots.places` as arc fractions of the boundary, or places from the same
placement GA) and pushes the object to the goal, a small GA picking the active robots every
decision interval. `capture_and_push` does both. A replaceable `controller(step, t, obs) ->
{robot_id: [w1, w2]}` turns the supervisor's tasks into wheel speeds (default:
`planning.ProjectiveController`), so an external agent can drive the robots in lock step.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.kind import Cell, Kind, Plot, Policy, Reward, Series, Simulated, State, Table, Views
from sim.core.polygon import arc_points
from sim.kinds.swarm.capture import Capture
from sim.kinds.swarm.config import SwarmBase
from sim.kinds.swarm.diffdrive import DiffDrive
from sim.kinds.swarm.frames import ACTIVE_RGBA, LEGEND, SceneBuilder
from sim.kinds.swarm.mission import Mission, MissionResult, Places, StageFactory
from sim.kinds.swarm.placement import SwarmPlacementProblem, places_json
from sim.kinds.swarm.push import Push

ACTIVE_RGB = tuple(round(255 * ACTIVE_RGBA[k]) for k in "rgb")


def places_from_solution(solution: dict[str, Any]) -> Places:
    """The object-frame places of a decoded solution (`"robots": {"places": [...]}`)."""
    pl = solution["robots"]["places"]
    return Places(
        np.array([p["point"] for p in pl], float), np.array([p["normal"] for p in pl], float)
    )


class RemoteWheels:
    """An external agent's lock-step actions as the mission's wheel controller; keeps the
    sidestep count the agent reports (`avoidances`) and what the lock-step held."""

    def __init__(self, remote: Callable[[int, float, dict[str, Any]], Any]) -> None:
        self.remote = remote
        self.avoidances = 0

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, list[float]]:
        action = self.remote(step, t, obs)
        self.avoidances = int(action.get("avoidances", self.avoidances))
        return action["wheels"]

    @property
    def held(self) -> dict[str, int] | None:
        return self.remote.held


def _motion(ob: Any) -> str:
    """How an obstacle moves, in words for a legend."""
    if ob.waypoints is not None:
        return f"loops {len(ob.waypoints) + 1} waypoints at {abs(ob.speed):g} m/s"
    if ob.orbit > 0 and ob.speed != 0:
        way = "counter-clockwise" if ob.speed > 0 else "clockwise"
        return f"circles {ob.orbit:g} m about {tuple(ob.center)} {way}, {abs(ob.speed):g} m/s"
    return "stands still"


def _fmt(v: float | None, unit: str = "") -> str:
    return "-" if v is None else f"{v:.3g}{unit}"


class SwarmKindBase(Kind):
    """Shared by the swarm kinds: scene, simulation, result facts, presentation."""

    #: the mission's stages, in order
    stages: tuple[StageFactory, ...] = (Capture,)
    state_topic = "/swarm_capture/state"
    state_schema = "cosim.SwarmState"
    simulate_label = "simulate"

    def __init__(self, config: SwarmBase):
        super().__init__(config)
        self.drive = DiffDrive.from_config(config.robots)
        self.problem: SwarmPlacementProblem | None = SwarmPlacementProblem(config)
        self.last: dict[str, Any] = {}
        self.last_records: list[dict[str, Any]] = []  # state records of the last simulation

    def _goal(self) -> tuple[np.ndarray, float] | None:
        goal = getattr(self.config, "goal", None)
        return (np.asarray(goal.position, float), goal.tolerance) if goal else None

    def views(self) -> Views:
        """The arena framed on the action, lanes of the mission phase (and, when pushing, of
        the robots in the active set), and the mission by quantity."""
        root = self.state_topic.strip("/")
        goal = self._goal() is not None
        lanes = [Series(f"{root}/phase", "phase")]
        if goal:
            lanes.append(Series(f"{root}/robots/*/active", "r{0}"))
        states = (
            State("true", "{name} pushing", ACTIVE_RGB),
            State("false", "{name} idle", (60, 75, 110)),
            State("*", "{value}"),
        )
        title = "mission phase, robots pushing" if goal else "mission phase"
        solution = f"{root}/solution"
        plots = [
            Plot(
                "solution simulated",
                (Series(solution, "solution"),),
                states=(State("*", "#{value}"),),
            ),
            Plot(title, tuple(lanes), states=states),
        ]
        if goal:
            plots.append(
                Plot("distance to goal [m]", (Series(f"{root}/distance_to_goal", "distance"),))
            )
        plots += [
            Plot("robot gap to the object [m]", (Series(f"{root}/robots/*/gap", "r{0}"),)),
            Plot(
                "object position [m]",
                (Series(f"{root}/object/pose/0", "x"), Series(f"{root}/object/pose/1", "y")),
            ),
            Plot("object heading [rad]", (Series(f"{root}/object/pose/2", "heading"),)),
            Plot("wheel energy used [J]", (Series(f"{root}/energy", "energy"),)),
        ]
        focus = ("object", "expanded_boundary", "robots", "projected_images", "obstacles", "goal")
        return replace(
            super().views(), plots=tuple(plots), focus=focus, legend=LEGEND, solution=solution
        )

    def static_frames(self) -> list[Frame]:
        """The arena outline at t = 0; its metadata carries the object's outline (object frame,
        centred on the centre of gravity) and the robot radius, so a recording is drawable
        without the scenario."""
        w, h = 0.5 * self.config.arena.width, 0.5 * self.config.arena.height
        meta = {
            "object_vertices": json.dumps(self.config.object.vertices.round(9).tolist()),
            "robot_radius": repr(self.config.robots.radius),
        }
        ent = fg.entity(
            "arena",
            0,
            metadata=meta,
            lines=[
                fg.line(
                    [(-w, -h), (w, -h), (w, h), (-w, h)],
                    rgba=fg.color(0.6, 0.6, 0.6),
                    kind=fg.LINE_LOOP,
                )
            ],
        )
        return [Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update([ent]))]

    def scene_builder(self) -> SceneBuilder:
        """Turns this kind's mission records into state and scene frames."""
        c = self.config
        return SceneBuilder(
            self.state_topic,
            c.object.vertices,
            self.drive,
            c.placement.margin,
            c.planning.horizon_steps / c.sim.control_hz,
            self._goal(),
        )

    def run_mission(
        self,
        places: Places,
        on_record: Callable[[dict[str, Any]], None] | None = None,
        controller: Any = None,
    ) -> MissionResult:
        """One deterministic Exudyn run (a fresh Generator from the seed each time);
        `controller` turns tasks into wheel speeds (default: the projective planner)."""
        rng = np.random.default_rng(self.config.seed)
        mission = Mission(
            self.config, places, self.stages, rng, controller=controller, on_record=on_record
        )
        return mission.run()

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
        controller: Any = None,
    ) -> Simulated:
        """Run the mission of one placement. With `emit`, state and scene frames go out at
        every control step as the simulation makes them (live over Zenoh); the returned
        frames are then only the log lines, written after the run as without `emit`. With
        `controller` (lock-step), an external agent's actions drive the wheels."""
        places = self._places(solution)
        c = self.config
        builder = self.scene_builder()
        on_record = None
        if emit is not None:

            def on_record(rec: dict[str, Any]) -> None:
                for frame in builder.frames([rec], t0, index):
                    emit(frame)

        wheels = RemoteWheels(controller) if controller is not None else None
        res = self.run_mission(places, on_record, wheels)
        self.last_records = res.records
        frames = [] if emit is not None else builder.frames(res.records, t0, index)
        for t, text in res.events:
            ns = seconds_to_ns(t0 + t)
            frames.append(
                Frame("/log", "foxglove.Log", ns, fg.log(ns, f"solution {index}: {text}"))
            )
        self.last = places_json(places.points, places.normals, c.robots.radius, c.placement.margin)
        self.last["summary"] = res.summary
        return Simulated(frames=frames, summary=res.summary, duration=res.duration)

    def _places(self, solution: dict[str, Any] | None) -> Places:
        return places_from_solution(solution or {})

    def describe(self) -> dict[str, Any]:
        """result.json extras: the object, and the robots of the last simulated solution."""
        c = self.config
        out: dict[str, Any] = {
            "object": {
                "vertices": [[float(x), float(y)] for x, y in c.object.vertices],
                "mass": c.object.mass,
            },
            "robot_radius": c.robots.radius,
        }
        if self.last:
            out["robots"] = self.last["robots"]
            s = self.last["summary"]
            out["capture_time"] = s.get("capture_time")
            for key in ("reached", "final_distance", "push_time", "total_time", "energy_J"):
                if key in s:
                    out[key] = s[key]
        return out

    # -- presentation --------------------------------------------------------------------------
    def figures(
        self, run_dir: Path, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
    ) -> None:
        from sim.kinds.swarm.figures import ObstacleDrawing, arena, push_progress

        records = self.last_records
        c = self.config
        obstacles = [ObstacleDrawing(ob.path(), ob.radius, _motion(ob)) for ob in c.obstacles]
        goal = self._goal()
        caught = (self.last.get("summary") or {}).get("capture_time") if self.last else None
        verts, r = c.object.vertices, c.robots.radius
        arena(run_dir / "arena.png", records, verts, r, goal, obstacles, caught)
        push_progress(run_dir / "push.png", records, goal[1] if goal else None, caught)

    def _captured(self, sim: dict[str, Any]) -> str | Cell:
        if not sim["captured"]:
            return Cell("NO", alarm=True)
        return f"yes, at {_fmt(sim.get('capture_time'), ' s')} of sim time"

    def summary(self, result: dict[str, Any]) -> list[Table]:
        """What the simulation of the chosen placement gave (a list that fits 80 columns)."""
        sols = result["solutions"]
        chosen = next((s for s in sols if s.get("verification")), None)
        sim = chosen["verification"] if chosen else None
        robots = result.get("robots") or {}
        rows: list[list[str | Cell]] = [["robots", str(robots.get("count", ""))]]
        if chosen is not None and chosen.get("objectives"):
            quality = ", ".join(
                f"{k.replace('_', ' ')} {v:.3g}" for k, v in chosen["objectives"].items()
            )
            rows.append(["placement", f"#{sols.index(chosen)} of {len(sols)}: {quality}"])
        if chosen is not None and not chosen["feasible"]:
            rows.append(
                ["placement", Cell("INFEASIBLE: none met the constraints; ran the least bad", True)]
            )
        if sim:
            pen = ", ".join(
                f"{k.replace('_', '-')} {v * 1e3:.2g}" for k, v in sim["max_penetration"].items()
            )
            pen += " mm"
            rows += [
                ["captured", self._captured(sim)],
                ["sim time", _fmt(sim["sim_time"], " s")],
                ["energy", _fmt(sim["energy_J"], " J")],
                ["avoidance events", str(sim["avoidance_events"])],
                ["max penetration", pen],
            ]
            if sim.get("lockstep"):
                held = sim["lockstep"]
                text = (
                    f"agent silent: {held['held_steps']} steps held from step "
                    f"{held['first_held_step']}"
                )
                rows.append(["lock-step", Cell(text, alarm=True)])
            if "min_obstacle_gap" in sim:
                rows.append(["min obstacle gap", _fmt(sim["min_obstacle_gap"], " m")])
            if "reached" in sim:
                rows += [
                    ["goal reached", "yes" if sim["reached"] else Cell("NO", alarm=True)],
                    ["final distance", _fmt(sim["final_distance"], " m")],
                ]
                if "heading_error" in sim:
                    err = sim["heading_error"]
                    rows.append(
                        ["heading error", _fmt(None if err is None else np.degrees(err), "°")]
                    )
                rows += [
                    ["push time", _fmt(sim.get("push_time"), " s")],
                    ["decisions / repositions", f"{sim['decisions']} / {sim['repositions']}"],
                ]
        return [
            Table(title=f"{result['scenario']} (seed {result['seed']}): the simulation", rows=rows)
        ]

    def agent_policy(self) -> Policy:
        """The built-in projective planner, answering with wheel speeds and its sidestep count."""
        from sim.kinds.swarm.planning import ProjectiveController

        c = self.config
        planner = ProjectiveController(self.drive, c.planning, c.object.vertices)

        def policy(step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
            return {"wheels": planner(step, t, obs), "avoidances": planner.avoidances}

        return policy

    def reward(self) -> Reward:
        """Capture and push progress, m, and the end's bonus (`sim.kinds.swarm.reward`)."""
        from sim.kinds.swarm.reward import SwarmReward

        c = self.config
        goal = getattr(c, "goal", None)  # the pushing kinds have one
        position = goal.position if goal is not None else None
        return SwarmReward(c.object.vertices, c.robots.radius, position)


class SwarmCaptureKind(SwarmKindBase):
    stages = (Capture,)
    state_topic = "/swarm_capture/state"


class PushKind(SwarmKindBase):
    stages = (Push,)
    state_topic = "/push/state"

    def __init__(self, config: SwarmBase):
        super().__init__(config)
        if config.robots.places is not None:
            self.problem = None  # the places are given: nothing to optimise

    def _places(self, solution: dict[str, Any] | None) -> Places:
        if solution and "robots" in solution:
            return places_from_solution(solution)
        fr = self.config.robots.places
        if fr is None:
            raise ValueError("push needs robots.places or a solution with places")
        pts, nrm = arc_points(self.config.object.vertices, np.asarray(fr, float))
        return Places(pts, nrm)

    def _captured(self, sim: dict[str, Any]) -> str:
        return "at the start (push)"


class CaptureAndPushKind(SwarmKindBase):
    stages = (Capture, Push)
    state_topic = "/capture_and_push/state"
