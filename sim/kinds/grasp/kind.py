"""The `grasp` kind: synthesis problem, and the Exudyn verification of chosen grasps as frames.

Each verified grasp occupies its own window of simulated time, one after the other, so one
recording holds all of them on a single `sim_time` timeline.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.kind import Cell, Column, Kind, Plot, Series, Simulated, State, Table, Views
from sim.core.transforms import to_world
from sim.kinds.grasp.config import GraspConfig
from sim.kinds.grasp.problem import GraspProblem
from sim.kinds.grasp.verify import VerifyResult, VerifySettings, verify_grasp

OBJECT_RGBA = fg.color(0.85, 0.25, 0.2)
FINGER_RGBA = fg.color(0.3, 0.6, 1.0)
CANDIDATE_RGBA = fg.color(0.55, 0.55, 0.55, 0.7)
FORCE_RGBA = fg.color(0.1, 0.7, 0.3)
LOAD_RGBA = fg.color(0.95, 0.6, 0.1)
#: what the scene's markers mean (a panel beside the scene)
LEGEND = (
    ("red outline", "the object, as it moves under the load"),
    ("blue discs", "the fingers of the solution verified (numbered)"),
    ("grey dots", "the candidate contact points on the outline"),
    ("green arrows", "each finger's contact force"),
    ("orange arrow", "the disturbance load at the centre of gravity"),
)
#: one colour per finger in the plots (its F_x; F_y a lighter shade)
FINGER_PLOT_RGB = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189))
SCENE_PERIOD_S = 0.02  # 50 Hz is smooth to watch; the state topic keeps every sample


class GraspKind(Kind):
    """Everything the runner needs from the grasp kind."""

    state_topic = "/grasp/state"
    state_schema = "cosim.GraspState"
    simulate_label = "verify"

    def __init__(self, config: GraspConfig):
        super().__init__(config)
        self.problem: GraspProblem = GraspProblem(config)
        # as in the lecture: the sum of angles against the sum of moments
        self.pareto_axes = ("angle_sum", "moment_sum") if config.closure == "form" else None
        v = config.verify
        torque = v.torque if v.torque is not None else 0.25 * v.force * self.problem.scale
        self.settings = VerifySettings(
            force=v.force,
            torque=torque,
            directions=v.directions,
            phase_s=v.phase_s,
            stiffness=v.stiffness,
            mass=v.mass,
            disp_tol=v.disp_tol,
            rot_tol=v.rot_tol,
            preload=v.squeeze * max(v.force, torque / self.problem.scale),
            preload_cone=config.friction_margin,
            finger_radius=config.fingertip,
        )

    def views(self) -> Views:
        """Which solution is verified (a lane), and the verification by quantity: the
        fingers' contact forces, the object's displacement and rotation, the disturbance."""
        root = self.state_topic.strip("/")
        forces = []
        for i in range(self.config.finger_count):
            rgb = FINGER_PLOT_RGB[i % len(FINGER_PLOT_RGB)]
            light = tuple(round(c + 0.5 * (255 - c)) for c in rgb)
            forces.append(Series(f"{root}/contact_forces/{i}/0", f"finger {i + 1} F_x", rgb))
            forces.append(Series(f"{root}/contact_forces/{i}/1", f"finger {i + 1} F_y", light))
        plots = (
            Plot(
                "solution verified",
                (Series(f"{root}/solution", "solution"),),
                states=(State("*", "solution {value}"),),
            ),
            Plot("finger contact forces [N]", tuple(forces)),
            Plot(
                "object displacement [m]",
                (
                    Series(f"{root}/pose/0", "x", (31, 119, 180)),
                    Series(f"{root}/pose/1", "y", (255, 127, 14)),
                    Series(f"{root}/displacement", "|displacement|", (220, 220, 220)),
                ),
            ),
            Plot("object rotation [rad]", (Series(f"{root}/pose/2", "rotation", (44, 160, 44)),)),
            Plot(
                "disturbance load [N, N m]",
                (
                    Series(f"{root}/wrench/0", "F_x [N]", (255, 165, 40)),
                    Series(f"{root}/wrench/1", "F_y [N]", (255, 215, 120)),
                    Series(f"{root}/wrench/2", "M_z [N m]", (227, 119, 194)),
                ),
            ),
        )
        solution, words = f"{root}/solution", ("held", "slipped")
        return replace(
            super().views(), plots=plots, legend=LEGEND, solution=solution, outcomes=words
        )

    def describe(self) -> dict[str, Any]:
        """Kind-level facts for result.json: the polygon actually used."""
        return {
            "object": {
                "vertices": [[float(x), float(y)] for x, y in self.problem.vertices],
                "centroid": [float(c) for c in self.problem.centroid],
            }
        }

    def static_frames(self) -> list[Frame]:
        """The candidate points, drawn once at t = 0 (small: the fingers sit on them)."""
        pts = self.problem.boundary.points
        ent = fg.entity(
            "candidates",
            0,
            spheres=[fg.sphere(p, 0.07 * self.config.spacing, rgba=CANDIDATE_RGBA) for p in pts],
        )
        return [Frame("/scene", "foxglove.SceneUpdate", 0, fg.scene_update([ent]))]

    def simulate(
        self,
        solution: dict[str, Any],
        index: int,
        t0: float,
        emit: Any = None,
        controller: Any = None,
    ) -> Simulated:
        """Verify one grasp in Exudyn; frames are stamped from `t0` on. `emit` is not used:
        the check takes a tenth of a second, its frames are returned at once."""
        contacts = solution["contacts"]
        P = np.array([c["point"] for c in contacts], dtype=float)
        N = np.array([c["normal"] for c in contacts], dtype=float)
        mu = solution.get("mu")
        res = verify_grasp(self.problem.vertices, self.problem.centroid, P, N, mu, self.settings)
        frames = self._frames(res, P, index, t0)
        summary = {
            "max_displacement": float(res.max_displacement),
            "max_rotation": float(res.max_rotation),
            "passed": bool(res.passed),
            "disp_tol": self.settings.disp_tol,
            "rot_tol": self.settings.rot_tol,
        }
        if not res.passed:
            summary["reason"] = (
                f"the grasp does not hold: the object moved {1e3 * res.max_displacement:.2f} mm "
                f"(tolerance {1e3 * self.settings.disp_tol:.2f} mm) and turned "
                f"{np.degrees(res.max_rotation):.2f} deg (tolerance "
                f"{np.degrees(self.settings.rot_tol):.2f} deg) under the disturbances"
            )
        duration = float(res.t[-1] - res.t[0]) if len(res.t) else 0.0
        verdict = "holds" if res.passed else "does NOT hold"
        msg = (
            f"solution {index}: grasp {verdict} (max displacement "
            f"{1e3 * res.max_displacement:.2f} mm, rotation {np.degrees(res.max_rotation):.2f} deg)"
        )
        t_end = seconds_to_ns(t0 + duration)
        level = "info" if res.passed else "warning"
        frames.append(Frame("/log", "foxglove.Log", t_end, fg.log(t_end, msg, level=level)))
        return Simulated(frames=frames, summary=summary, duration=duration)

    def _frames(self, res: VerifyResult, P: np.ndarray, index: int, t0: float) -> list[Frame]:
        frames: list[Frame] = []
        outline = self.problem.vertices - self.problem.centroid
        c0 = self.problem.centroid
        force_scale = 0.25 * self.problem.scale / max(self.settings.force, 1e-12)
        finger_r = 0.3 * self.config.spacing
        fingers = [fg.sphere(p, finger_r, rgba=FINGER_RGBA) for p in P]
        loop = {"kind": fg.LINE_LOOP, "thickness": 0.02 * self.problem.scale}
        # numbered as in the plots, outside the object beside each finger
        away = P - c0
        away /= np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
        labels = [
            fg.text(p + 2.5 * finger_r * a, f"finger {i + 1}", rgba=FINGER_RGBA)
            for i, (p, a) in enumerate(zip(P, away, strict=True))
        ]
        ns0 = seconds_to_ns(t0)
        frames.append(
            Frame(
                "/scene",
                "foxglove.SceneUpdate",
                ns0,
                fg.scene_update([fg.entity("fingers", ns0, spheres=fingers, texts=labels)]),
            )
        )
        # the state at every sample; the scene (heavier) at most every SCENE_PERIOD_S
        next_scene = -1.0
        for k, t in enumerate(res.t):
            rel = float(t - res.t[0])
            ns = seconds_to_ns(t0 + rel)
            x, y, th = (float(v) for v in res.pose[k])
            forces = res.contact_forces[k]
            wrench = res.wrench[k]
            state = {
                "t": t0 + rel,
                "solution": index,
                "pose": [x, y, th],
                "wrench": [float(w) for w in wrench],
                "contact_forces": [[float(f[0]), float(f[1])] for f in forces],
                "displacement": float(np.hypot(x, y)),
                "rotation": abs(th),
            }
            frames.append(Frame(self.state_topic, "cosim.GraspState", ns, state))
            if rel + 1e-9 < next_scene and k != len(res.t) - 1:
                continue
            next_scene = rel + SCENE_PERIOD_S
            centre = c0 + np.array([x, y])
            world = to_world((*centre, th), outline)
            arrows = [
                fg.arrow(p, f * force_scale, rgba=FORCE_RGBA)
                for p, f in zip(P, forces, strict=True)
                if np.hypot(*f) * force_scale > 1e-4
            ]
            if np.hypot(wrench[0], wrench[1]) > 1e-9:
                arrows.append(fg.arrow(centre, wrench[:2] * force_scale, rgba=LOAD_RGBA))
            entities = [
                fg.entity("object", ns, lines=[fg.line(world, rgba=OBJECT_RGBA, **loop)]),
                fg.entity("forces", ns, arrows=arrows),
            ]
            frames.append(Frame("/scene", "foxglove.SceneUpdate", ns, fg.scene_update(entities)))
        return frames

    # -- presentation --------------------------------------------------------------------------
    def figures(
        self, run_dir: Path, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
    ) -> None:
        from sim.kinds.grasp.figures import grasps

        focus = None if self.config.closure == "form" else self.problem.focus_point
        grasps(run_dir / "grasps.png", solutions, self.describe(), self.problem.objectives, focus)

    def summary(self, result: dict[str, Any]) -> list[Table]:
        """Three tables that fit an 80-column terminal: the grasps shown (refined and checked
        ones, else the first GA ones) with their objectives and the Exudyn check; what IPOPT
        did to each refined one; and the verdict: the best grasp by each objective, how many
        hold, how many refinements improved on their GA seed."""
        sols = result["solutions"]
        shown = [s for s in sols if s["stage"] == "refined" or s.get("verification")]
        listed = _listed(shown, sols)
        shown = shown or sols[:8]
        objectives = list(self.problem.objectives)
        tables = [
            Table(
                title=f"{result['scenario']} (seed {result['seed']}): {listed}",
                columns=[Column("#", numeric=True)]
                + [Column(_header(o), numeric=True) for o in objectives]
                + [Column("Exudyn"), Column("disp mm", True), Column("rot °", True)],
                rows=[[str(sols.index(s)), *_values(s, objectives), *_check(s)] for s in shown],
                caption="↑ maximised, ↓ minimised; Exudyn: held under the disturbances? "
                "largest displacement and rotation",
            )
        ]
        refined = [s for s in shown if s["stage"] == "refined"]
        if refined:
            tables.append(
                Table(
                    title="refinement by IPOPT, from a GA solution each",
                    columns=[
                        Column("#", numeric=True),
                        Column("from GA #", numeric=True),
                        Column("IPOPT"),
                        Column("iterations", numeric=True),
                        Column("improved"),
                    ],
                    rows=[
                        [
                            str(sols.index(s)),
                            str(s.get("seed_solution", "")),
                            _ipopt(s.get("solver", {}).get("status", "")),
                            str(s.get("solver", {}).get("iterations", "")),
                            "yes" if s.get("improved") else "no: kept the GA grasp",
                        ]
                        for s in refined
                    ],
                )
            )
        tables.append(
            Table(title="outcome", rows=_verdict(sols, shown, refined, objectives, self.config))
        )
        return tables


_IPOPT = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "acceptable",
    "Maximum_Iterations_Exceeded": "iteration limit",
    "Maximum_CpuTime_Exceeded": "time limit",
    "Infeasible_Problem_Detected": "infeasible",
    "Restoration_Failed": "restoration failed",
    "Search_Direction_Becomes_Too_Small": "step too small",
}
_ARROW = {"max": "↑", "min": "↓"}
_UNIT = {"rad": "°", "m^2": "m²", "m^3": "m³"}


def _ipopt(status: str) -> str | Cell:
    text = _IPOPT.get(status, status.replace("_", " ").lower() or "-")
    return text if status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") else Cell(text)


def _header(o: Any) -> str:
    unit = _UNIT.get(o.unit, o.unit)
    return f"{_ARROW[o.sense]} {o.name.replace('_', ' ')}" + (f" {unit}" if unit else "")


def _shown(o: Any, v: float) -> float:
    return float(np.degrees(v)) if o.unit == "rad" else float(v)


def _values(s: dict[str, Any], objectives: list[Any]) -> list[str | Cell]:
    return [f"{_shown(o, s['objectives'][o.name]):.3g}" for o in objectives]


def _check(s: dict[str, Any]) -> list[str | Cell]:
    ver = s.get("verification")
    if not ver:
        return ["-" if s["feasible"] else Cell("infeasible", alarm=True), "", ""]
    return [
        "holds" if ver["passed"] else Cell("FAILS", alarm=True),
        f"{ver['max_displacement'] * 1e3:.3g}",
        f"{np.degrees(ver['max_rotation']):.2g}",
    ]


def _listed(shown: list[dict[str, Any]], sols: list[dict[str, Any]]) -> str:
    """What the first table lists, out of how many solutions result.json holds."""
    refined = sum(s["stage"] == "refined" for s in shown)
    checked = sum(bool(s.get("verification")) for s in shown)
    found = [s for s in sols if s["stage"] != "exact"]  # the exact front is the yardstick
    if not shown:
        return f"the first {min(8, len(found))} of {len(found)} GA solutions"
    what = "refined and checked" if refined and checked else ("refined" if refined else "checked")
    return f"{len(shown)} of {len(found)} solutions, {what}"


def _verdict(
    sols: list[dict[str, Any]],
    shown: list[dict[str, Any]],
    refined: list[dict[str, Any]],
    objectives: list[Any],
    config: GraspConfig,
) -> list[list[str | Cell]]:
    rows: list[list[str | Cell]] = []
    feasible = [s for s in shown if s["feasible"]]
    for o in objectives:
        if not feasible:
            break
        pick = max if o.sense == "max" else min
        best = pick(feasible, key=lambda s, o=o: s["objectives"][o.name])
        unit = _UNIT.get(o.unit, o.unit)
        ver = best.get("verification")
        held = "" if not ver else (", holds" if ver["passed"] else ", FAILS the check")
        space = "" if unit == "°" else " "
        value = f"{_shown(o, best['objectives'][o.name]):.3g}{f'{space}{unit}' if unit else ''}"
        text = f"#{sols.index(best)}: {value}{held}"
        rows.append(
            [f"best {o.name.replace('_', ' ')}", Cell(text, alarm=bool(ver) and not ver["passed"])]
        )
    checked = [s for s in shown if s.get("verification")]
    if checked:
        held = sum(bool(s["verification"]["passed"]) for s in checked)
        text = f"{held}/{len(checked)} hold"
        rows.append(["Exudyn check", text if held == len(checked) else Cell(text, alarm=True)])
    if refined:
        better = sum(bool(s.get("improved")) for s in refined)
        limit = sum(
            s.get("solver", {}).get("status") == "Maximum_Iterations_Exceeded" for s in refined
        )
        text = f"{better}/{len(refined)} improved on their GA grasp"
        if limit:
            text += f"; {limit} stopped at refine.max_iter = {config.refine.max_iter}"
        rows.append(["refinement", text])
    return rows
