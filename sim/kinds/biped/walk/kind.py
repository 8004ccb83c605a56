"""The `biped_walk` kind: wavefront footstep planning over a heightmap, then the learned and
refined gait of every step walked end to end in Exudyn on the terrain's mesh.

At construction: terrain features -> speed map -> fast marching from the goal -> the path
down the arrival time -> footsteps -> each step's biped config and the learned gait
(`WalkProblem`). The runner refines the learned gaits (no GA: `Problem.warm_start`), then
`simulate` walks them. Scene: the terrain coloured by height and, beside it, the same mesh
coloured by arrival time (hidden when the Rerun view opens), both with the path and the
footsteps; the walking skeleton."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.heightmap import height_colours, mesh
from sim.core.kind import Cell, Kind, Simulated, StepChart, Table, Views
from sim.kinds.biped import energy as we
from sim.kinds.biped.kind import BipedKind, outcome_scene, walk_views
from sim.kinds.biped.walk import footsteps as fs
from sim.kinds.biped.walk import terrain as walk_terrain
from sim.kinds.biped.walk.config import BipedWalkConfig
from sim.kinds.biped.walk.problem import NP, WalkProblem, step_config

PATH_RGBA = fg.color(0.1, 0.3, 0.9)
FOOT_RGBA = {"left": fg.color(0.95, 0.6, 0.1), "right": fg.color(0.2, 0.8, 0.9)}
GOAL_RGBA = fg.color(0.85, 0.3, 0.95)
#: most vertices a side of the drawn meshes
DISPLAY_SIDE = 120
#: m between the vertices of the mesh Exudyn's feet touch
CONTACT_SPACING = 0.04
LIFT = 0.004
#: what the plan's markers mean (before the biped's own)
LEGEND = (
    ("terrain", "coloured by height: low green, then sand, high white"),
    ("blue line / magenta ball", "the planned path down the arrival time / the goal"),
    ("orange / cyan outlines", "the planned left / right footholds"),
    ("arrival-time map", "hidden: show world/arrival_time in the blueprint panel"),
)


def time_colours(t: np.ndarray) -> list[dict[str, float]]:
    """Arrival time: early blue, late yellow (viridis); never reached grey."""
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    ok = np.isfinite(t)
    s = np.zeros_like(t)
    if ok.any():
        s[ok] = (t[ok] - t[ok].min()) / max(float(np.ptp(t[ok])), 1e-9)
    rgba = cmap(s)
    rgba[~ok] = (0.4, 0.4, 0.4, 1.0)
    return [fg.color(*c[:3]) for c in rgba]


class WalkKind(Kind):
    state_topic = "/biped_walk/state"
    state_schema = "cosim.BipedState"
    simulate_label = "walk"
    _scene = BipedKind._scene  # the skeleton, soles, support polygon, CoM, ZMP and CoP
    _recorder = BipedKind._recorder  # its state and scene frames per record

    def __init__(self, config: BipedWalkConfig) -> None:
        super().__init__(config)
        from sim.kinds.biped import learned

        self.ground = walk_terrain.build(config)
        self.speed = fs.speed_map(self.ground, config)
        self.arrival = fs.arrival_time(self.ground, config, self.speed)
        self.path = fs.descend(
            self.arrival, self.ground, config.start, config.goal, config.footsteps.goal_tol / 2
        )
        self.footsteps = fs.plan_footsteps(self.ground, config, self.path)
        steps = self.footsteps.steps
        self.step_configs = [
            step_config(config, s, len(steps), steps[i - 1] if i else None)
            for i, s in enumerate(steps)
        ]
        model = (
            learned.load_cached(str(config.model_file))
            if config.model_file is not None
            else learned.shipped(config.gait.model)
        )
        self.problem: WalkProblem = WalkProblem(self.step_configs, steps, model)
        self._model = self.problem.problems[0].setup.model

    # -- frames ----------------------------------------------------------------------------
    def views(self) -> Views:
        """The biped's views; the arrival-time copy of the plan starts hidden (it stands
        beside the terrain and would halve the scene); the footstep NLPs' work per step."""
        base = walk_views(self.state_topic, super().views())
        legend = (*LEGEND, *base.legend)
        steps = StepChart("steps", "work", "work of the footstep's NLP", "J", "footstep")
        hidden = ("arrival_time", "plan_on_arrival_time")
        return replace(base, hidden=hidden, legend=legend, steps=(steps,))

    def _display_mesh(self):
        g = self.ground
        spacing = max(g.extent) / (DISPLAY_SIDE - 1)
        return mesh(g, spacing if spacing > g.resolution else None)

    def _on_ground(self, xy: np.ndarray, dx: float = 0.0) -> list[tuple[float, float, float]]:
        xy = np.asarray(xy, float).reshape(-1, 2)
        z = self.ground.height(xy) + LIFT
        return [(float(x) + dx, float(y), float(h)) for (x, y), h in zip(xy, z, strict=True)]

    def _soles(self, dx: float) -> list[dict[str, Any]]:
        f = self.config.robot.foot
        corners = np.array(
            [
                [f.l_af, 0.5 * f.l_fw],
                [-f.l_ab, 0.5 * f.l_fw],
                [-f.l_ab, -0.5 * f.l_fw],
                [f.l_af, -0.5 * f.l_fw],
            ]
        )
        out = []
        feet = [(self.footsteps.start_pose, "left")]
        feet += [(s.landing, "right" if s.side == "left" else "left") for s in self.footsteps.steps]
        for (x, y, _, yaw), side in feet:
            c, s = np.cos(yaw), np.sin(yaw)
            pts = np.column_stack(
                [
                    x + c * corners[:, 0] - s * corners[:, 1],
                    y + s * corners[:, 0] + c * corners[:, 1],
                ]
            )
            out.append(
                fg.line(
                    self._on_ground(pts, dx),
                    rgba=FOOT_RGBA[side],
                    kind=fg.LINE_LOOP,
                    thickness=0.006,
                )
            )
        return out

    def static_frames(self) -> list[Frame]:
        m = self._display_mesh()
        t = np.ma.filled(self.arrival, np.nan)
        from sim.core.heightmap import GridSampler

        reached = np.isfinite(t)
        filled = np.where(reached, t, 0.0)
        at = GridSampler(np.stack([filled, reached.astype(float)], -1), self.ground.resolution)(
            m.points[:, :2].copy()
        )
        t_at = np.where(at[:, 1] > 0.999, at[:, 0], np.nan)  # all four neighbours reached
        dx = self.ground.extent[0] + 0.5  # the arrival-time copy stands beside the terrain
        shifted = m.points + np.array([dx, 0.0, 0.0])
        entities = [
            fg.entity(
                "terrain",
                0,
                triangles=[
                    fg.triangles(
                        m.points,
                        m.triangles.ravel(),
                        rgba=fg.color(0.5, 0.5, 0.4),
                        colors=height_colours(m.points[:, 2]),
                    )
                ],
            ),
            fg.entity(
                "arrival_time",
                0,
                triangles=[
                    fg.triangles(
                        shifted,
                        m.triangles.ravel(),
                        rgba=fg.color(0.4, 0.4, 0.4),
                        colors=time_colours(t_at),
                    )
                ],
            ),
        ]
        for name, off in (("plan", 0.0), ("plan_on_arrival_time", dx)):
            lines = [fg.line(self._on_ground(self.path, off), rgba=PATH_RGBA, thickness=0.01)]
            lines += self._soles(off)
            goal = self._on_ground(np.array([self.config.goal]), off)[0]
            entities.append(
                fg.entity(name, 0, lines=lines, spheres=[fg.sphere(goal, 0.05, rgba=GOAL_RGBA)])
            )
        return [Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update(entities))]

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
        controller: Any = None,
    ) -> Simulated:
        """Walk every planned step with its gait on the terrain's mesh in Exudyn."""
        from sim.kinds.biped.exudyn_model import (
            MeshGround,
            PlannedController,
            make_walk_plan,
            walk,
        )
        from sim.kinds.biped.walk.steering import Steering

        c = self.config
        x = np.asarray(solution["P_vector"], float)
        Ps = [x[NP * k : NP * (k + 1)] for k in range(len(self.step_configs))]
        start = self.footsteps.start_pose
        plan = make_walk_plan(
            self.step_configs, Ps, c.verify.control_dt, np.array(start[:3]), start[3]
        )
        ground = MeshGround(mesh(self.ground, CONTACT_SPACING))
        frames: list[Frame] = []
        out = emit if emit is not None else frames.append
        self.walked: list[list[float]] = []
        record = self._recorder(index, t0, out)
        steering = None
        if controller is None and c.footsteps.steer:
            v = c.verify
            steering = Steering(
                plan,
                self.step_configs,
                Ps,
                self.footsteps.steps,
                self.problem.model,
                PlannedController(plan, v.balance_gain, v.balance_rate_gain),
                c.footsteps,
                v.control_dt,
                steppable=lambda pose: fs.sole_ok(
                    self.ground, c.robot.foot, pose, c.footsteps.sole_tol
                ),
            )
            controller = steering
        n_per = round(c.gait.step_time / c.verify.control_dt)
        stance_feet: list[list[float]] = []

        def on_records(batch: list[dict[str, Any]]) -> None:
            self.walked.extend(rec["com"][:2] for rec in batch)
            for rec in batch:  # the stance foot at each step's middle (single support)
                if round(rec["t"] / c.verify.control_dt) % n_per == n_per // 2:
                    stance_feet.append(sole_centre(rec["soles"][rec["stance"]], c.robot.foot))
            record(batch)

        res = walk(
            self.step_configs[0],
            Ps[0],
            controller=controller,
            on_records=on_records,
            plan=plan,
            ground=ground,
        )
        s = res.summary
        goal = np.asarray(c.goal, float)
        com = np.asarray(self.walked[-1]) if self.walked else np.asarray(c.start)
        s = s | {"final_distance_to_goal": float(np.linalg.norm(com - goal))}
        s |= fs.path_deviation(self.path, np.asarray(stance_feet), "walked_midpoint")
        if steering is not None and steering.log:
            errs = [e["stance_error"] for e in steering.log]
            s |= {
                "steering": {
                    "stance_error_mean": float(np.mean(errs)),
                    "stance_error_max": float(np.max(errs)),
                    "steps": steering.log,
                }
            }
        duration = float(s["sim_time"])
        ns = seconds_to_ns(t0 + duration)
        verdict = f"fell at {s['fall_time']:.2f} s" if s["fell"] else f"walked {s['steps']} steps"
        text = f"solution {index}: {verdict}, {s['final_distance_to_goal']:.2f} m from the goal"
        frames.append(
            Frame(
                "/log",
                "foxglove.Log",
                ns,
                fg.log(ns, text, level="warning" if s["fell"] else "info"),
            )
        )
        tol = c.footsteps.goal_tol
        summary = s | _walk_verdict(s, tol)
        if res.records:
            scene = outcome_scene(res.records[-1]["com"], summary, verdict, ns)
            frames.append(Frame("/scene", "foxglove.SceneUpdate", ns, scene))
        return Simulated(frames=frames, summary=summary, duration=duration)

    def describe(self) -> dict[str, Any]:
        seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        feet = [self.footsteps.start_pose] + [s.landing for s in self.footsteps.steps]
        deviation = fs.path_deviation(self.path, np.array(feet)[:, :2], "midpoint")
        t = np.ma.filled(self.arrival, np.nan)
        return {
            "terrain": {
                "extent": list(self.ground.extent),
                "resolution": self.ground.resolution,
                "obstacle_share": float(self.ground.obstacle.mean()),
            },
            "plan": {
                "path_length": float(seg.sum()),
                "arrival_time_at_start": float(t[self.ground.cell(self.config.start)]),
                "steps": len(self.footsteps.steps),
                "footholds_refused": self.footsteps.rejected,
                **deviation,
                "learned_model": self.problem.model.name,
                "steps_outside_dataset": self.problem.outside_dataset(),
                "footsteps": [
                    {
                        "side": s.side,
                        "length": s.length,
                        "turn": s.turn,
                        "rise": s.rise,
                        "terrain": s.terrain,
                        "landing": [float(v) for v in s.landing],
                    }
                    for s in self.footsteps.steps
                ],
            },
        }

    def figures(self, run_dir: Path, solutions, history) -> None:
        from sim.kinds.biped.walk.figures import walk_figure

        walked = next((s["verification"] for s in solutions if s.get("verification")), None)
        walk_figure(run_dir / "walk.png", self, getattr(self, "walked", []), walked)

    def summary(self, result: dict[str, Any]) -> list[Table]:
        sols = [s for s in result["solutions"] if "steps" in s]
        if not sols:
            return []
        best = min(sols, key=lambda s: (not s["feasible"], s["objectives"]["work"]))
        plan = result["plan"]
        rows: list[list[str | Cell]] = [
            ["path", f"{plan['path_length']:.2f} m, {plan['steps']} steps"],
            ["stage", best["stage"]],
            ["work W", f"{best['objectives']['work']:.4g} J"],
            [
                "feasible steps",
                f"{best['feasible_steps']} of {len(best['steps'])}"
                if best["feasible"]
                else Cell(f"{best['feasible_steps']} of {len(best['steps'])}", True),
            ],
        ]
        walked = next((s["verification"] for s in sols if s.get("verification")), None)
        if walked:
            rows.append(
                [
                    "walk",
                    Cell(f"fell at {walked['fall_time']:.2f} s", True)
                    if walked["fell"]
                    else f"{walked['steps']} steps",
                ]
            )
            rows.append(["to the goal", f"{walked['final_distance_to_goal']:.2f} m"])
            if walked.get("walked_midpoint_deviation_mean") is not None:
                rows.append(
                    [
                        "midpoints off the path",
                        f"planned {plan.get('midpoint_deviation_mean', float('nan')):.3f} m, "
                        f"walked {walked['walked_midpoint_deviation_mean']:.3f} m mean",
                    ]
                )
            if walked.get("steering"):
                st = walked["steering"]
                rows.append(
                    [
                        "stance feet off the plan",
                        f"{st['stance_error_mean']:.3f} m mean, {st['stance_error_max']:.3f} max",
                    ]
                )
            rows.extend(we.summary_rows(walked))
        return [Table(title=f"{result['scenario']} (seed {result['seed']})", rows=rows)]


def sole_centre(corners, foot) -> list[float]:
    """x-y of the sole point under the ankle from the sole's corners (toe-left, toe-right,
    heel-right, heel-left)."""
    c = np.asarray(corners, float)
    heel, toe = 0.5 * (c[2] + c[3]), 0.5 * (c[0] + c[1])
    p = heel + (toe - heel) * foot.l_ab / (foot.l_ab + foot.l_af)
    return [float(p[0]), float(p[1])]


def _walk_verdict(s: dict[str, Any], tol: float) -> dict[str, Any]:
    """The walk passes when it did not fall and its centre of mass ended within the goal
    tolerance (`footsteps.goal_tol`); otherwise `reason` says which, in numbers."""
    why = []
    if s["fell"]:
        walked = f"after {s.get('steps_walked', 0)} of {s['steps']} steps"
        why.append(f"the biped fell at {s['fall_time']:.2f} s, {walked}")
    if s["final_distance_to_goal"] > tol:
        away = s["final_distance_to_goal"]
        why.append(f"it ended {away:.2f} m from the goal (tolerance {tol:g} m)")
    why += we.doubts(s)
    return {"passed": not why, **({"reason": "; ".join(why)} if why else {})}
