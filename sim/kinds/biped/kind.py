"""The `biped` kind on the contract of `sim.core.kind`: the GA over the gait's 9 parameters, the
IPOPT refinement (the GA's samples, then densely where needed), the step walked several times
in Exudyn, and a 3D scene: the ground (flat, slope or stairs), the skeleton, the soles, the
support polygon, the centre of mass, the planned ZMP and the measured centre of pressure."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.kind import (
    Camera,
    Cell,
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
from sim.kinds.biped import energy as we
from sim.kinds.biped.config import BipedConfig
from sim.kinds.biped.gait import PARAM_NAMES
from sim.kinds.biped.model import JOINTS
from sim.kinds.biped.problem import BipedProblem

PASSED_RGBA = fg.color(0.3, 0.85, 0.4)
FAILED_RGBA = fg.color(1.0, 0.25, 0.2)
GROUND_RGBA = fg.color(0.45, 0.5, 0.45)
BONE_RGBA = fg.color(0.9, 0.9, 0.95)
SOLE_RGBA = fg.color(0.3, 0.6, 1.0)
SUPPORT_RGBA = fg.color(1.0, 0.85, 0.2)
COM_RGBA = fg.color(1.0, 0.3, 0.3)
ZMP_RGBA = fg.color(0.2, 0.9, 0.4)
COP_RGBA = fg.color(1.0, 0.5, 0.1)
#: the planar view of the ground: the walk goes along +x
GROUND_WIDTH = 1.0
#: stair treads alternate between these shades, risers are darker (so the climb reads)
TREAD_RGBA = (fg.color(0.55, 0.6, 0.55), fg.color(0.42, 0.47, 0.42))
RISER_RGBA = fg.color(0.25, 0.28, 0.25)
EDGE_RGBA = fg.color(0.85, 0.85, 0.8)
#: what the scene's markers mean (a panel beside the scene)
LEGEND = (
    ("white lines", "the skeleton"),
    ("blue outlines", "the soles"),
    ("yellow outline", "the support polygon (soles on the ground)"),
    ("red sphere", "the centre of mass (a big red ball and a red label: a fall)"),
    ("green / orange dot", "the planned ZMP / the measured centre of pressure (CoP)"),
)


def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull of points (k, 2), Andrew's monotone chain."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.asarray(pts, float)

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2:
                (ax, ay), (bx, by) = out[-2], out[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0:
                    break
                out.pop()
            out.append(p)
        return out[:-1]

    return np.asarray(half(pts) + half(reversed(pts)), float)


def _stair_shading(points: np.ndarray, tris: np.ndarray) -> tuple[list, list]:
    """Vertex colours and edge lines that make a flight of stairs read as one: treads in two
    alternating shades, risers darker (the mesh has no normals, so one colour would look
    flat), and each tread outlined. Tread and riser quads have vertices of their own."""
    colours: list = [GROUND_RGBA] * len(points)
    edges = []
    levels = sorted({round(float(z), 6) for z in points[:, 2]})
    for quad in np.asarray(tris).reshape(-1, 2, 3):  # two triangles per quad
        idx = sorted(set(quad.ravel().tolist()))
        z = points[idx, 2]
        if np.ptp(z) > 1e-9:  # a riser
            for i in idx:
                colours[i] = RISER_RGBA
            continue
        shade = TREAD_RGBA[levels.index(round(float(z[0]), 6)) % 2]
        for i in idx:
            colours[i] = shade
        outline = [(float(x), float(y), float(h) + 0.001) for x, y, h in points[idx]]
        edges.append(fg.line(outline, rgba=EDGE_RGBA, kind=fg.LINE_LOOP, thickness=0.003))
    return colours, edges


def walk_views(state_topic: str, base: Views) -> Views:
    """A 3D scene; lanes of the stance foot and the solution walked; joint angles and torques
    per leg and torso; the work so far; the CoP against the planned ZMP (the biped kinds)."""
    root = state_topic.strip("/")
    parts = {"left leg": range(0, 6), "right leg": range(6, 12), "torso": range(12, 14)}

    def joints(leaf: str, title: str) -> list[Plot]:
        return [
            Plot(
                f"{part} {title}",
                tuple(
                    Series(f"{root}/{leaf}/{j}", JOINTS[j].removeprefix("l_").removeprefix("r_"))
                    for j in idx
                ),
            )
            for part, idx in parts.items()
        ]

    lanes = (Series(f"{root}/stance", "stance foot"), Series(f"{root}/solution", "solution"))
    plots = (
        Plot("stance foot, solution walked", lanes, states=(State("*", "{name}: {value}"),)),
        *joints("q", "joint angles [rad]"),
        *joints("torque", "joint torques [N m]"),
        Plot("work so far [J]", (Series(f"{root}/work", "sum of |tau theta_dot| dt"),)),
        Plot(
            "CoP - planned ZMP in the stance foot [m]",
            (Series(f"{root}/cop_error", "|CoP - ZMP|"),),
        ),
    )
    words = ("walked", "failed")
    return replace(
        base,
        scene="3d",
        plots=plots,
        camera=Camera("skeleton", span=1.3, azimuth=65.0, elevation=20.0),
        legend=LEGEND,
        solution=f"{root}/solution",
        outcomes=words,
    )


class BipedKind(Kind):
    state_topic = "/biped/state"
    state_schema = "cosim.BipedState"
    simulate_label = "walk"

    def __init__(self, config: BipedConfig) -> None:
        super().__init__(config)
        self.problem: BipedProblem = BipedProblem(config)
        self._model = self.problem.setup.model

    def views(self) -> Views:
        return walk_views(self.state_topic, super().views())

    def static_frames(self) -> list[Frame]:
        """The ground the robot walks on (the triangles Exudyn's feet touch)."""
        from sim.kinds.biped.exudyn_model import make_ground

        c = self.config
        ground = make_ground(c, c.verify.steps)
        points, tris = ground.points, ground.triangles
        if ground.kind == "stairs":  # the same treads, as wide as the strip below
            points = points * np.array([1.0, 0.5 * GROUND_WIDTH / np.abs(points[:, 1]).max(), 1.0])
        else:  # a strip along the walk, not the whole plane Exudyn has
            x0, x1 = -0.4, (c.verify.steps + 1) * c.gait.step_length + 0.4
            h = np.tan(ground.slope)
            w = 0.5 * GROUND_WIDTH
            points = np.array(
                [[x0, -w, x0 * h], [x1, -w, x1 * h], [x1, w, x1 * h], [x0, w, x0 * h]]
            )
        if ground.kind == "stairs":
            colours, edges = _stair_shading(points, tris)
            tri = fg.triangles(points, tris.ravel(), rgba=GROUND_RGBA, colors=colours)
            ent = fg.entity("ground", 0, triangles=[tri], lines=edges)
        else:
            ent = fg.entity(
                "ground", 0, triangles=[fg.triangles(points, tris.ravel(), rgba=GROUND_RGBA)]
            )
        return [Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update([ent]))]

    def _scene(self, rec: dict[str, Any], ns: int) -> dict[str, Any]:
        links = self._model.links
        pos = rec["links"]
        bones = []
        for link in links:
            if link.parent >= 0:
                bones += [pos[links[link.parent].name], pos[link.name]]
        soles = [
            fg.line(pts, rgba=SOLE_RGBA, kind=fg.LINE_LOOP, thickness=0.004)
            for pts in rec["soles"].values()
        ]
        feet = rec["feet"]
        touching = [
            np.asarray(rec["soles"][side])[:, :2]
            for side in rec["soles"]
            if feet[side]["force"][2] > 1.0
        ]
        lines = [fg.line(bones, rgba=BONE_RGBA, kind=fg.LINE_LIST, thickness=0.012), *soles]
        if touching:
            hull = _convex_hull(np.vstack(touching))
            z = min(p[2] for pts in rec["soles"].values() for p in pts) + 0.002
            lines.append(
                fg.line(
                    [(x, y, z) for x, y in hull],
                    rgba=SUPPORT_RGBA,
                    kind=fg.LINE_LOOP,
                    thickness=0.006,
                )
            )
        points = [
            fg.sphere(rec["com"], 0.03, rgba=COM_RGBA),
            fg.sphere(rec["zmp_planned"], 0.015, rgba=ZMP_RGBA),
        ]
        if rec["cop"] is not None:
            points.append(fg.sphere(rec["cop"], 0.015, rgba=COP_RGBA))
        entities = [
            fg.entity("skeleton", ns, lines=lines),
            fg.entity("com_zmp_cop", ns, spheres=points),
        ]
        return fg.scene_update(entities)

    def _recorder(
        self, index: int, t0: float, out: Callable[[Frame], None]
    ) -> Callable[[list[dict[str, Any]]], None]:
        """`walk`'s on_records: per record a state frame (with the work so far, at the
        control rate, and the CoP's distance from the planned ZMP) and a scene frame."""
        work = [0.0]
        last_t: list[float | None] = [None]

        def on_records(batch: list[dict[str, Any]]) -> None:
            for rec in batch:
                t = float(rec["t"])
                if last_t[0] is not None:
                    work[0] += (t - last_t[0]) * float(
                        np.sum(np.abs(np.asarray(rec["torque"]) * np.asarray(rec["qd"])))
                    )
                last_t[0] = t
                ns = seconds_to_ns(t0 + t)
                cop_error = None
                if rec["cop_in_foot"] is not None:
                    cop_error = float(
                        np.linalg.norm(np.subtract(rec["cop_in_foot"][:2], rec["zmp_in_foot"][:2]))
                    )
                data = rec | {
                    "t": t0 + t,
                    "solution": index,
                    "work": work[0],
                    "cop_error": cop_error,
                }
                out(Frame(self.state_topic, "cosim.BipedState", ns, data))
                out(Frame("/scene", "foxglove.SceneUpdate", ns, self._scene(rec, ns)))

        return on_records

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Callable[[Frame], None] | None = None,
        controller: Any = None,
    ) -> Simulated:
        """Walk the solution's step `verify.steps` times in Exudyn; state and scene frames every
        control step (emitted in batches while the walk runs when `emit` is given)."""
        from sim.kinds.biped.exudyn_model import walk

        frames: list[Frame] = []
        out = emit if emit is not None else frames.append
        res = walk(
            self.config,
            np.asarray(solution["P_vector"], float),
            controller=controller,
            on_records=self._recorder(index, t0, out),
        )
        s = res.summary
        duration = float(s["sim_time"])
        ns = seconds_to_ns(t0 + duration)
        verdict = f"fell at {s['fall_time']:.2f} s" if s["fell"] else f"walked {s['steps']} steps"
        text = f"solution {index}: {verdict}, {s['distance']:.3f} m"
        level = "warning" if s["fell"] else "info"
        frames.append(Frame("/log", "foxglove.Log", ns, fg.log(ns, text, level=level)))
        walked = f"after {s.get('steps_walked', 0)} of {s['steps']} steps"
        why = [f"the biped fell at {s['fall_time']:.2f} s, {walked}"] if s["fell"] else []
        why += we.doubts(s)
        summary = s | {"passed": not why, **({"reason": "; ".join(why)} if why else {})}
        if res.records:
            scene = outcome_scene(res.records[-1]["com"], summary, verdict, ns)
            frames.append(Frame("/scene", "foxglove.SceneUpdate", ns, scene))
        return Simulated(frames=frames, summary=summary, duration=duration)

    def describe(self) -> dict[str, Any]:
        c = self.config
        facts: dict[str, Any] = {}
        model = self.problem.learned_model
        if model is not None:
            from sim.kinds.biped.learned import FEATURES, descriptors

            facts["warm_start"] = {
                "model": model.name,
                "trained_on": model.source,
                "descriptors": dict(zip(FEATURES, descriptors(c).tolist(), strict=True)),
            }
        return facts | {
            "robot": {"mass": self._model.mass, "links": len(self._model.links), "dof": 14},
            "terrain": c.terrain.model_dump(mode="json"),
            "gait": {
                "step_length": c.gait.step_length,
                "step_time": c.gait.step_time,
                "turn": c.gait.turn,
            },
        }

    # -- presentation --------------------------------------------------------------------------
    def figures(
        self, run_dir: Path, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
    ) -> None:
        """gait.png of the best feasible (else best) solution: joint angles and torques over one
        step, the ZMP inside the feet; with a learned warm start, its model
        (gait_model.skops, loadable with `gait.warm_start: <run>/gait_model.skops`)."""
        from sim.kinds.biped.figures import gait_data, gait_figure

        model = self.problem.learned_model
        if model is not None:  # the warm start's model goes with the run (skops)
            model.save(run_dir / "gait_model.skops")
        best = self._best(solutions)
        if best is not None:
            data = gait_data(self.problem, np.asarray(best["P_vector"], float))
            data["margin_text"] = self._margin_text(best)  # the summary's words and numbers
            gait_figure(run_dir / "gait.png", data)

    def _margin_text(self, sol: dict[str, Any]) -> str:
        """The least ZMP margin at the GA's samples and at the dense ones (IPOPT's), each
        named with its sample count: the two numbers differ, so neither is shown bare."""
        n = sum(self.problem.setup.samples)
        text = f"{1e3 * sol['zmp_margin']:.1f} mm at the GA's {n} samples"
        dense = sol.get("zmp_margin_dense")
        if dense is not None:
            m = n * self.config.gait.dense_factor
            text += f", {1e3 * dense:.1f} mm at {m} dense samples"
        return text

    @staticmethod
    def _best(solutions: list[dict[str, Any]]) -> dict[str, Any] | None:
        pool = [s for s in solutions if "P_vector" in s]
        if not pool:
            return None
        return min(pool, key=lambda s: (not s["feasible"], s["objectives"]["work"]))

    def summary(self, result: dict[str, Any]) -> list[Table]:
        """The best step (W, ZMP margin, P) and its walk in Exudyn."""
        best = self._best(result["solutions"])
        if best is None:
            return []
        rows: list[list[str | Cell]] = [
            ["stage", best["stage"]],
            ["work W", f"{best['objectives']['work']:.4g} J per step"],
            [
                "feasible",
                "yes"
                if best["feasible"]
                else Cell("NO: " + "; ".join(best.get("violated", [])) or "NO", True),
            ],
            ["ZMP margin", self._margin_text(best)],
            ["P", ", ".join(f"{v:.3g}" for v in best["P_vector"])],
        ]
        walked = next(
            (s["verification"] for s in result["solutions"] if s.get("verification")), None
        )
        if walked:
            rows.append(
                [
                    "fell",
                    Cell(f"YES, at {walked['fall_time']:.2f} s", True) if walked["fell"] else "no",
                ]
            )
            rows.append(["walk", f"{walked['steps']} steps, {walked['distance']:.3f} m"])
            if walked.get("cop_vs_zmp_in_foot_mean") is not None:
                rows.append(
                    ["CoP vs planned ZMP", f"{1e3 * walked['cop_vs_zmp_in_foot_mean']:.1f} mm mean"]
                )
            err, plan = walked["torque_rms_error"], walked["torque_rms_plan"]
            rows.append(["torques vs plan", f"{err:.2f} N m RMS (plan {plan:.2f})"])
            rows.extend(we.summary_rows(walked))
        caption = "P: " + ", ".join(PARAM_NAMES)
        return [
            Table(title=f"{result['scenario']} (seed {result['seed']})", rows=rows, caption=caption)
        ]

    def agent_policy(self) -> Policy:
        """The planned gait with the ankle correction, as the built-in walk does; it learns P
        from the first observation."""
        from sim.kinds.biped.exudyn_model import PlannedController, make_plan

        v = self.config.verify
        ctrl: list[PlannedController] = []

        def policy(step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
            if not ctrl:
                plan = make_plan(self.config, np.asarray(obs["gait"], float), v.steps, v.control_dt)
                ctrl.append(PlannedController(plan, v.balance_gain, v.balance_rate_gain))
            return ctrl[0](step, t, obs)

        return policy

    def reward(self) -> Reward:
        """Distance walked, m, less the work and a fall (`sim.kinds.biped.reward`)."""
        from sim.kinds.biped.reward import BipedReward

        return BipedReward(self.config.robot.total_mass, self.config.gait.step_time)


def outcome_scene(com: list[float], summary: dict[str, Any], what: str, ns: int) -> dict:
    """The walk's outcome in the 3D scene, where it ended: a green label, or a red one and a
    red ball at the centre of mass when the check failed (a fall reads as a fall, not only
    as a log line)."""
    passed = bool(summary.get("passed"))
    reason = str(summary.get("reason", ""))
    label = f"{what}: passed" if passed else f"FAILED: {reason[:90]}"
    rgba = PASSED_RGBA if passed else FAILED_RGBA
    above = (com[0], com[1], com[2] + 0.5)
    balls = [] if passed else [fg.sphere(com, 0.06, rgba=FAILED_RGBA)]
    texts = [fg.text(above, label, rgba=rgba, font_size=16.0)]
    return fg.scene_update([fg.entity("outcome", ns, texts=texts, spheres=balls)])
