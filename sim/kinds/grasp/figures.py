"""`grasps.png`: the checked (else refined) grasps drawn on the object, one panel each.

Each panel is titled with the solution's row in the summary table (`#n`, its index in
result.json), its stage and the Exudyn verdict; the objectives follow one a line, angles in
degrees as in the table. Fingers push along the inward normal (arrows); with friction, the
friction cone of each finger is drawn as a wedge.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from sim.core.problem import Objective
from sim.core.transforms import rot

MAX_PANELS = 6
_UNIT = {"rad": "°", "m^2": "m²", "m^3": "m³"}


def _objective_lines(sol: dict[str, Any], objectives: Sequence[Objective]) -> list[str]:
    """One line per objective as the summary table shows it (angles in degrees)."""
    lines = []
    for o in objectives:
        value = sol["objectives"][o.name]
        unit = _UNIT.get(o.unit, o.unit)
        shown = math.degrees(value) if o.unit == "rad" else value
        space = "" if unit == "°" else " "
        lines.append(f"{o.name.replace('_', ' ')} {shown:.3g}{space}{unit}".rstrip())
    return lines


def _verdict(sol: dict[str, Any]) -> tuple[str, str]:
    ver = sol.get("verification")
    if not ver:
        return "not checked", "0.3"
    return ("holds", "tab:green") if ver["passed"] else ("FAILS", "tab:red")


def grasps_figure(
    solutions: list[dict[str, Any]],
    scene: dict[str, Any],
    objectives: Sequence[Objective],
    focus: Callable[[np.ndarray, np.ndarray], np.ndarray | None] | None = None,
) -> Figure | None:
    """The checked (else refined) grasps, one panel each, titled by their table row.
    `focus(P, N)`: where the friction cones meet (force closure), drawn with the contact
    triangle so that the panel shows what `triangle_area` and `force_focus` measure."""
    chosen = [s for s in solutions if s.get("verification")] or [
        s for s in solutions if s["stage"] == "refined"
    ]
    chosen = chosen[:MAX_PANELS]
    if not chosen or "object" not in scene:
        return None
    verts = np.array(scene["object"]["vertices"])
    cg = np.array(scene["object"]["centroid"])
    size = float(np.ptp(verts, axis=0).max())
    lo, hi = verts.min(axis=0) - 0.3 * size, verts.max(axis=0) + 0.3 * size
    aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])
    cols = len(chosen) if len(chosen) <= 3 else math.ceil(len(chosen) / 2)
    rows = math.ceil(len(chosen) / cols)
    n_lines = 1 + max(len(_objective_lines(s, objectives)) for s in chosen)
    panel_w = 3.2
    panel_h = panel_w * aspect + 0.17 * n_lines + 0.1
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(panel_w * cols, panel_h * rows),
        squeeze=False,
        layout="constrained",
    )
    closed = np.vstack([verts, verts[:1]])
    for ax in axes.ravel()[len(chosen) :]:
        ax.axis("off")
    for ax, sol in zip(axes.ravel(), chosen, strict=False):
        ax.fill(closed[:, 0], closed[:, 1], color="#f4c7c3", ec="#c0392b")
        ax.plot(*cg, "k+", ms=10)
        mu = sol.get("mu") or 0.0
        for c in sol["contacts"]:
            p, nrm = np.array(c["point"]), np.array(c["normal"])
            if mu > 0:  # the friction cone about the inward normal, drawn outside the object
                half = math.atan(mu)
                edges = [p - 0.22 * size * (rot(a) @ nrm) for a in (-half, half)]
                ax.fill(*np.column_stack([p, *edges]), color="tab:blue", alpha=0.12, lw=0)
                for e in edges:
                    ax.plot(*np.column_stack([p, e]), c="tab:blue", lw=0.6, alpha=0.6)
            tail = p - 0.25 * size * nrm
            ax.annotate("", xy=p, xytext=tail, arrowprops=dict(arrowstyle="->", color="tab:blue"))
            ax.plot(*p, "o", c="tab:blue", ms=6)
        P = np.array([c["point"] for c in sol["contacts"]])
        where = focus(P, np.array([c["normal"] for c in sol["contacts"]])) if focus else None
        if where is not None:
            tri = np.vstack([P, P[:1]])
            ax.plot(tri[:, 0], tri[:, 1], ls="--", lw=0.8, c="0.35")
            ax.plot(*np.column_stack([cg, where]), ls=":", lw=1.0, c="tab:purple")
            ax.plot(*where, "x", c="tab:purple", ms=7)
        verdict, colour = _verdict(sol)
        stage = sol["stage"]
        if stage == "refined" and not sol.get("improved", True):  # as the summary says it
            stage = f"GA #{sol['seed_solution']} kept"
        ax.set_title(f"#{solutions.index(sol)} {stage}: {verdict}", fontsize=9, color=colour)
        ax.set_xlabel("\n".join(_objective_lines(sol, objectives)), fontsize=7.5)
        ax.set_aspect("equal")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_xticks([])
        ax.set_yticks([])
        for spine in ax.spines.values():
            spine.set_visible(False)
    notes = ["# = row of the summary table", "arrows: finger forces along the inward normals"]
    if any(s.get("mu") for s in chosen):
        notes.append("wedges: friction cones")
    if focus is not None:
        notes.append("dashed: contact triangle; x: where the cones meet (force focus)")
    lines = [", ".join(notes[:2]), ", ".join(notes[2:])] if cols < 3 else ["; ".join(notes)]
    fig.suptitle("\n".join(line for line in lines if line), fontsize=7.5)
    return fig


def grasps(path: Path, *args: Any, **kwargs: Any) -> None:
    """Write `grasps_figure(...)` to `path` (nothing if there is nothing to draw)."""
    fig = grasps_figure(*args, **kwargs)
    if fig is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
