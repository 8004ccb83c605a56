"""The `swarm_capture` kind: the placement GA, and the capture of the moving object in Exudyn.

Unlike grasp, the Exudyn run is the heart of it: robots drive to their places on the expanded
boundary around the moving object, close in and hold it by contact alone. A replaceable
`controller(step, t, obs) -> {robot_id: [w1, w2]}` turns the supervisor's tasks into wheel
speeds (default: `sim.kinds.swarm.planning.ProjectiveController`), so an external agent can drive
the robots in lock step.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.kind import Simulated
from sim.kinds.swarm.config import SwarmBase
from sim.kinds.swarm.diffdrive import DiffDrive
from sim.kinds.swarm.frames import SceneBuilder
from sim.kinds.swarm.mission import Mission, MissionResult, Places
from sim.kinds.swarm.placement import SwarmPlacementProblem, places_json


def places_from_solution(solution: dict[str, Any]) -> Places:
    """The object-frame places of a decoded solution (`"robots": {"places": [...]}`)."""
    pl = solution["robots"]["places"]
    return Places(
        np.array([p["point"] for p in pl], float), np.array([p["normal"] for p in pl], float)
    )


class SwarmKindBase:
    """Shared by the swarm kinds: scene, simulation, result facts."""

    mode = "capture"
    state_topic = "/swarm_capture/state"

    def __init__(self, config: SwarmBase, controller: Any = None):
        self.config = config
        self.controller = controller
        self.drive = DiffDrive.from_config(config.robots)
        self.problem: SwarmPlacementProblem | None = SwarmPlacementProblem(config)
        self.last: dict[str, Any] = {}
        self.last_records: list[dict[str, Any]] = []  # state records of the last simulation

    def _goal(self) -> tuple[np.ndarray, float] | None:
        goal = getattr(self.config, "goal", None)
        return (np.asarray(goal.position, float), goal.tolerance) if goal else None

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

    def run_mission(self, places: Places, on_record=None) -> MissionResult:
        """One deterministic Exudyn run (a fresh Generator from the seed each time)."""
        rng = np.random.default_rng(self.config.seed)
        mission = Mission(
            self.config, places, self.mode, rng, controller=self.controller, on_record=on_record
        )
        return mission.run()

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
    ) -> Simulated:
        """Run the mission of one placement. With `emit`, state and scene frames go out at
        every control step as the simulation makes them (live over Zenoh); the returned
        frames are then only the log lines, written after the run as without `emit`."""
        places = self._places(solution)
        c = self.config
        builder = self.scene_builder()
        on_record = None
        if emit is not None:

            def on_record(rec: dict[str, Any]) -> None:
                for frame in builder.frames([rec], t0, index):
                    emit(frame)

        res = self.run_mission(places, on_record)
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


class SwarmCaptureKind(SwarmKindBase):
    mode = "capture"
    state_topic = "/swarm_capture/state"
