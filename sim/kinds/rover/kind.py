"""A minimal `rover` kind for the runner (`sim.kind.Kind`): the problem, one Exudyn drive per
chosen solution as `/rover/state` frames, a flat placeholder scene (rocks, start, goal,
paths, with the 2D helpers of `sim.foxglove`), a log line per drive and terrain.png. The
real presentation (terrain as a 3D mesh, the rover moving, force arrows, the lecture's table
in the summary) is still to come."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sim import foxglove as fg
from sim.frames import Frame, seconds_to_ns
from sim.kind import Simulated
from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.drive import simulate
from sim.kinds.rover.figures import terrain_png
from sim.kinds.rover.problem import RoverProblem

ROCK_RGBA = fg.color(0.45, 0.45, 0.45)
START_RGBA = fg.color(1.0, 1.0, 1.0)
GOAL_RGBA = fg.color(1.0, 0.8, 0.0)
PATH_RGBA = fg.color(0.1, 0.4, 0.9)
TRACK_RGBA = fg.color(0.9, 0.3, 0.6)


class RoverKind:
    state_topic = "/rover/state"

    def __init__(self, config: RoverConfig, controller: Any = None):
        self.config = config
        self.problem = RoverProblem(config)
        self.controller = controller
        self.driven: list[np.ndarray] = []

    def describe(self) -> dict[str, Any]:
        t = self.problem.terrain
        return {
            "terrain": {"extent": list(t.extent), "resolution": t.resolution},
            "rocks": [[float(v) for v in r] for r in t.rocks],
            "start": list(self.config.start),
            "goal": list(self.config.goal),
        }

    def static_frames(self) -> list[Frame]:
        rocks = [
            fg.sphere((float(x), float(y)), float(r), rgba=ROCK_RGBA)
            for x, y, r in self.problem.terrain.rocks
        ]
        ends = [
            fg.sphere(tuple(self.config.start), 0.3, rgba=START_RGBA),
            fg.sphere(tuple(self.config.goal), 0.3, rgba=GOAL_RGBA),
        ]
        ent = fg.entity("terrain", 0, spheres=rocks + ends)
        return [Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update([ent]))]

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
    ) -> Simulated:
        frames: list[Frame] = []

        def on_record(rec: dict[str, Any]) -> None:
            data = rec | {"t": t0 + rec["t"], "solution": index}
            frame = Frame(self.state_topic, "cosim.RoverState", seconds_to_ns(data["t"]), data)
            if emit is not None:
                emit(frame)
            else:
                frames.append(frame)

        path = np.asarray(solution["path"], float)
        res = simulate(
            self.config, self.problem.terrain, path, controller=self.controller, on_record=on_record
        )
        track = np.array([r["position"] for r in res.records])
        self.driven.append(track)
        duration = res.records[-1]["t"] if res.records else 0.0
        ns = seconds_to_ns(t0 + duration)
        lines = [fg.line(path[:, :2], rgba=PATH_RGBA)]
        if len(track) > 1:
            lines.append(fg.line(track[:, :2], rgba=TRACK_RGBA))
        scene = fg.scene_update([fg.entity(f"drive{index}", ns, lines=lines)])
        frames.append(Frame("/scene", "foxglove.SceneUpdate", ns, scene))
        s = res.summary
        text = f"solution {index}: {s['ended']} after {s['time']:.1f} s"
        level = "info" if s["reached"] else "warning"
        frames.append(Frame("/log", "foxglove.Log", ns, fg.log(ns, text, level=level)))
        return Simulated(frames=frames, summary=res.summary, duration=duration)

    def write_pictures(self, run_dir: Path, solutions: list[dict[str, Any]]) -> None:
        """terrain.png: the height map, rocks, the front's best path for each objective, the
        refined paths and the driven tracks."""
        paths: dict[str, np.ndarray] = {}
        front = [s for s in solutions if s.get("stage") == "ga" and "path" in s]
        for name in ("f1", "f2", "f3", "f4"):
            if front:
                best = min(front, key=lambda s, n=name: s["all_objectives"][n])
                paths[f"front, least {name}"] = np.asarray(best["path"], float)
        for i, s in enumerate(x for x in solutions if x.get("stage") == "refined"):
            paths[f"refined {i}"] = np.asarray(s["path"], float)
        for i, track in enumerate(self.driven):
            paths[f"driven {i}"] = track
        t = self.problem.terrain
        terrain_png(
            run_dir / "terrain.png",
            t.heights,
            t.resolution,
            t.rocks,
            paths,
            self.config.start,
            self.config.goal,
            title=self.config.name,
        )
