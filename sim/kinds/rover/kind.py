"""The `rover` kind on the contract of `sim.core.kind`: the GA over the potential field's
weights, the refined path, one Exudyn drive per chosen solution, and a 3D scene: the terrain
as a coloured mesh, rocks, start and goal, the planned path, and the rover moving (chassis in
its own frame `rover`, wheels, traction and normal-force arrows at the contacts)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.heightmap import height_colours
from sim.core.kind import (
    Camera,
    Cell,
    Column,
    Kind,
    Plot,
    Policy,
    Reward,
    Series,
    Simulated,
    State,
    Table,
    Views,
)
from sim.core.transforms import quat_between, quat_from_rpy, quat_multiply
from sim.kinds.rover.config import OBJECTIVE_NAMES, RoverConfig
from sim.kinds.rover.problem import WEIGHT_NAMES, RoverProblem
from sim.kinds.rover.table import trend
from sim.kinds.rover.terrain import mesh

ROCK_RGBA = fg.color(0.55, 0.5, 0.45)
START_RGBA = fg.color(0.95, 0.95, 0.95)
GOAL_RGBA = fg.color(1.0, 0.8, 0.0)
PATH_RGBA = fg.color(0.1, 0.45, 0.95)
TRACK_RGBA = fg.color(0.95, 0.3, 0.6)
CHASSIS_RGBA = fg.color(0.85, 0.85, 0.9)
WHEEL_RGBA = fg.color(0.15, 0.15, 0.15)
NORMAL_RGBA = fg.color(0.2, 0.8, 0.3)
TRACTION_RGBA = fg.color(0.95, 0.45, 0.1)
#: the display mesh keeps at most this many vertices a side (the drive uses the full grid)
DISPLAY_SIDE = 96
#: the path and track are drawn this far above the ground, m
LIFT = 0.05
#: m of arrow per N of force at the wheels
FORCE_SCALE = 0.01
#: wheel axles: a cylinder's axis (z) turned onto the chassis' y axis
AXLE = quat_from_rpy(np.pi / 2, 0.0, 0.0)
#: what the scene's markers mean (a panel beside the scene)
LEGEND = (
    ("terrain", "coloured by height: low green, then sand, high white; grey domes: rocks"),
    ("white / yellow sphere", "start / goal"),
    ("blue line", "the refined path the rover follows"),
    ("pink line", "the track the rover drove"),
    (
        "green / orange arrows",
        f"normal force / traction at each wheel ({1 / FORCE_SCALE:.0f} N per m)",
    ),
)
#: an arrow's orientation (along +x) turned straight up or down, for the normal forces
UP, DOWN = quat_between((1, 0, 0), (0, 0, 1)), quat_between((1, 0, 0), (0, 0, -1))


class RoverKind(Kind):
    state_topic = "/rover/state"
    state_schema = "cosim.RoverState"
    simulate_label = "drive"

    def __init__(self, config: RoverConfig) -> None:
        super().__init__(config)
        self.problem: RoverProblem = RoverProblem(config)
        self.driven: list[np.ndarray] = []

    def topics(self) -> dict[str, str]:
        """The default topics and the chassis pose (`/tf`, the `rover` frame the body is in)."""
        return super().topics() | {"/tf": "foxglove.FrameTransforms"}

    # -- frames ----------------------------------------------------------------------------
    def views(self) -> Views:
        """A 3D scene; the solution driven as a lane; per wheel (0..5: front, middle, rear axle,
        left then right) its speed, traction, normal force and motor torque."""
        root = self.state_topic.strip("/")

        def wheels(leaf: str, title: str) -> Plot:
            return Plot(title, (Series(f"{root}/wheels/{leaf}/*", "wheel {0}"),))

        plots = (
            Plot(
                "solution driven",
                (Series(f"{root}/solution", "solution"),),
                states=(State("*", "solution {value}"),),
            ),
            wheels("omega", "wheel speeds [rad/s]"),
            wheels("traction", "traction [N]"),
            wheels("normal", "normal forces [N]"),
            wheels("torque", "motor torques [N m]"),
        )
        words = ("reached the goal", "failed")
        return replace(
            super().views(),
            scene="3d",
            plots=plots,
            camera=Camera("body", span=9.0),
            legend=LEGEND,
            solution=f"{root}/solution",
            outcomes=words,
        )

    def _ground(self, xy: np.ndarray) -> np.ndarray:
        """Terrain height at points (k, 2), rocks included."""
        return self.problem.terrain.sampler("heights")(np.atleast_2d(xy))[..., 0]

    def static_frames(self) -> list[Frame]:
        """The terrain mesh coloured by height, the rocks, start and goal, at t = 0."""
        t = self.problem.terrain
        spacing = max(t.extent) / (DISPLAY_SIDE - 1)
        m = mesh(t, spacing if spacing > t.resolution else None)
        ground = fg.triangles(
            m.points,
            m.triangles.ravel(),
            rgba=fg.color(0.5, 0.5, 0.4),
            colors=height_colours(m.points[:, 2]),
        )
        rocks = [
            fg.sphere(
                (x, y, float(self._ground(np.array([[x, y]]))[0]) - 0.3 * r), r, rgba=ROCK_RGBA
            )
            for x, y, r in t.rocks
        ]
        ends = []
        for xy, rgba, label in (
            (self.config.start, START_RGBA, "start"),
            (self.config.goal, GOAL_RGBA, "goal"),
        ):
            z = float(self._ground(np.array([xy]))[0])
            ends.append(fg.sphere((xy[0], xy[1], z + 0.2), 0.2, rgba=rgba))
            ends.append(fg.text((xy[0], xy[1], z + 0.8), label, rgba=rgba))
        entities = [
            fg.entity("terrain", 0, triangles=[ground]),
            fg.entity("rocks", 0, spheres=rocks),
            fg.entity("ends", 0, spheres=ends[0::2], texts=ends[1::2]),
        ]
        return [Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update(entities))]

    def _lifted(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, float)[:, :2]
        return np.column_stack([xy, self._ground(xy) + LIFT])

    def _rover_frames(self, rec: dict[str, Any], t0: float, track: list) -> list[Frame]:
        """The chassis pose as frame `rover` and the wheels and force arrows (world) at one
        control step; the driven track every second."""
        ns = seconds_to_ns(t0 + rec["t"])
        pos, quat = rec["position"], rec["orientation"]
        tf = fg.frame_transforms([fg.frame_transform(ns, "world", "rover", pos, quat)])
        r = self.config.rover
        chassis = fg.cube(
            (0.0, 0.0, 0.0), r.chassis_size, rgba=CHASSIS_RGBA, orientation=(0, 0, 0, 1)
        )
        wheel_q = quat_multiply(quat, AXLE)
        wheels, arrows = [], []
        w = rec["wheels"]
        for contact, n, tr in zip(w["contact"], w["normal"], w["traction"], strict=True):
            hub = (contact[0], contact[1], contact[2] + r.wheel_radius)
            wheels.append(
                fg.cylinder(hub, r.wheel_radius, 0.08, rgba=WHEEL_RGBA, orientation=wheel_q)
            )
            if abs(n) > 1e-3:  # vertical: one of two fixed turns (no rotation solved per arrow)
                up = fg.arrow(
                    contact, (abs(n) * FORCE_SCALE, 0.0), rgba=NORMAL_RGBA, shaft_diameter=0.02
                )
                up["pose"] = fg.pose3(contact, UP if n > 0 else DOWN)
                arrows.append(up)
            if abs(tr) > 1e-3:  # horizontal, along the heading
                yaw = np.arctan2(
                    2 * (quat[3] * quat[2] + quat[0] * quat[1]),
                    1 - 2 * (quat[1] ** 2 + quat[2] ** 2),
                )
                d = tr * FORCE_SCALE
                arrows.append(
                    fg.arrow(
                        contact,
                        (d * np.cos(yaw), d * np.sin(yaw)),
                        rgba=TRACTION_RGBA,
                        shaft_diameter=0.02,
                    )
                )
        entities = [
            fg.entity("body", ns, frame_id="rover", cubes=[chassis]),
            fg.entity("wheels", ns, cylinders=wheels),
            fg.entity("wheel_forces", ns, arrows=arrows),
        ]
        track.append([pos[0], pos[1], pos[2] - r.hub_depth - r.wheel_radius + LIFT])
        if len(track) % round(self.config.sim.control_hz) == 1:
            entities.append(
                fg.entity("track", ns, lines=[fg.line(track, rgba=TRACK_RGBA, thickness=0.06)])
            )
        return [
            Frame("/tf", "foxglove.FrameTransforms", ns, tf),
            Frame("/scene", "foxglove.SceneUpdate", ns, fg.scene_update(entities)),
        ]

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
        controller: Any = None,
    ) -> Simulated:
        """Drive along the solution's path in Exudyn; state, pose and scene frames every
        control step (emitted as they are made when `emit` is given)."""
        from sim.kinds.rover.drive import simulate

        frames: list[Frame] = []
        out = emit if emit is not None else frames.append
        track: list[list[float]] = []
        path = np.asarray(solution["path"], float)
        ns0 = seconds_to_ns(t0)
        planned = fg.line(self._lifted(path), rgba=PATH_RGBA, thickness=0.08)
        out(
            Frame(
                "/scene",
                "foxglove.SceneUpdate",
                ns0,
                fg.scene_update([fg.entity("path", ns0, lines=[planned])]),
            )
        )

        def on_record(rec: dict[str, Any]) -> None:
            data = rec | {"t": t0 + rec["t"], "solution": index}
            out(Frame(self.state_topic, "cosim.RoverState", seconds_to_ns(data["t"]), data))
            for frame in self._rover_frames(rec, t0, track):
                out(frame)

        res = simulate(
            self.config,
            self.problem.terrain,
            path,
            controller=controller,
            on_record=on_record,
            duration=self.config.verify.max_time,
        )
        self.driven.append(np.array([r["position"] for r in res.records]))
        duration = res.records[-1]["t"] if res.records else 0.0
        ns = seconds_to_ns(t0 + duration)
        tail: list[Frame] = []
        if len(track) > 1:
            line = fg.line(track, rgba=TRACK_RGBA, thickness=0.06)
            tail.append(
                Frame(
                    "/scene",
                    "foxglove.SceneUpdate",
                    ns,
                    fg.scene_update([fg.entity("track", ns, lines=[line])]),
                )
            )
        s = res.summary
        text = f"solution {index}: {s['ended']} after {s['time']:.1f} s"
        level = "info" if s["reached"] else "warning"
        tail.append(Frame("/log", "foxglove.Log", ns, fg.log(ns, text, level=level)))
        return Simulated(frames=frames + tail, summary=s, duration=duration)

    def describe(self) -> dict[str, Any]:
        t = self.problem.terrain
        return {
            "terrain": {"extent": list(t.extent), "resolution": t.resolution},
            "rocks": [[float(v) for v in r] for r in t.rocks],
            "start": list(self.config.start),
            "goal": list(self.config.goal),
        }

    # -- presentation --------------------------------------------------------------------------
    def figures(
        self, run_dir: Path, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
    ) -> None:
        """terrain.png: the height map, rocks, the path of each single-objective run, the
        refined paths and the driven tracks."""
        from sim.kinds.rover.figures import terrain_png

        paths: dict[str, np.ndarray] = {}
        for s in solutions:
            if s["stage"] == "single":
                paths[f"least {s['optimised']} (GA alone)"] = np.asarray(s["path"], float)
        # named by their index in result.json, as the summary and Rerun name them
        for i, s in enumerate(solutions):
            if s["stage"] == "refined":
                paths[f"refined #{i}"] = np.asarray(s["path"], float)
        simulated = sorted(
            (i for i, s in enumerate(solutions) if s.get("verification")),
            key=lambda i: solutions[i]["verification"].get("t_start", 0.0),
        )
        for i, track in zip(simulated, self.driven, strict=False):  # in the order driven
            paths[f"driven #{i}"] = track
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

    def summary(self, result: dict[str, Any]) -> list[Table]:
        """The lecture's table (each objective alone: its value and w1..w4, and whether the
        trend holds) and the solutions driven in Exudyn."""
        tables = []
        singles = [s for s in result["solutions"] if s["stage"] == "single"]
        if singles:
            rows: list[list[str | Cell]] = []
            for s in singles:
                w = s["weights"]
                value = s["objectives"][s["optimised"]]
                rows.append(
                    [
                        s["optimised"],
                        f"{value:.4g}",
                        *(f"{w[n]:.2f}" for n in WEIGHT_NAMES),
                        "yes" if s["feasible"] else Cell("no", True),
                    ]
                )
            verdict = trend(singles)
            tables.append(
                Table(
                    title="each objective alone (the lecture's table)",
                    columns=[
                        Column("objective"),
                        Column("value", True),
                        *(Column(n, True) for n in WEIGHT_NAMES),
                        Column("feas."),
                    ],
                    rows=rows,
                    caption="lecture's trend (w1 largest, then w4; w2, w3 smallest): "
                    + ("holds" if verdict["holds"] else "does not hold")
                    + " at this GA seed; one seed says little (the weights are not normalised"
                    " by the forces' sizes, and other GA seeds differ): not a physics check",
                )
            )
        driven = [(i, s) for i, s in enumerate(result["solutions"]) if s.get("verification")]
        rows = []
        for i, s in driven:
            v = s["verification"]
            f = s.get("all_objectives") or s["objectives"]
            sim_f = v.get("objectives") or {}
            gap = v.get("relative_difference") or {}
            vals = [
                f"{f.get(n, float('nan')):.3g}/{sim_f.get(n, float('nan')):.3g}"
                for n in OBJECTIVE_NAMES
            ]
            vals.append(
                "/".join(f"{100 * gap.get(n, float('nan')):+.0f}" for n in ("f1", "f2", "f3"))
            )
            parts = v.get("f3_parts") or {}
            model_parts = v.get("quasi_static_f3_parts") or {}
            turning = (
                f"{parts.get('turning', float('nan')):.3g}/"
                f"{model_parts.get('turning', float('nan')):.3g}"
            )
            ended = v["ended"] if v["reached"] else Cell(v["ended"], alarm=True)
            rows.append([str(i), s["stage"], *vals, turning, ended, f"{v['time']:.1f}"])
        tables.append(
            Table(
                title=f"{result['scenario']} (seed {result['seed']}): driven in Exudyn",
                columns=[
                    Column("#", True),
                    Column("stage"),
                    *(Column(n, True) for n in OBJECTIVE_NAMES),
                    Column("gap %", True),
                    Column("f3 turn", True),
                    Column("drive"),
                    Column("s", True),
                ],
                rows=rows,
                caption="f planned/driven: f1 wheel-speed ratio, f2 traction/normal, f3 J, f4 m;"
                " gap: f1/f2/f3 driven against the model on the driven track, %; f3 turn: the"
                " sides' opposite drives' part of f3, driven/model, J",
            )
        )
        return tables

    def agent_policy(self) -> Policy:
        """The built-in path follower; it learns the path from the first observation."""
        from sim.kinds.rover.follower import PathFollower

        follower: list[PathFollower] = []

        def policy(step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
            if not follower:
                follower.append(PathFollower(np.asarray(obs["path"], float), self.config))
            return follower[0](step, t, obs)

        return policy

    def reward(self) -> Reward:
        """Progress towards the goal, m, and the end's bonus (`sim.kinds.rover.reward`)."""
        from sim.kinds.rover.reward import RoverReward

        return RoverReward(self.config.goal)
