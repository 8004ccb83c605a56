"""gait.png: joint angles and torques over one step, and the ZMP inside the support polygons.

Drawn from plain arrays (`gait_data` makes them from a problem and P), so a recording or a
result.json can be drawn without the optimiser.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.kinds.biped import gait
from sim.kinds.biped.model import JOINTS

PHASE_COLOURS = {"DSP1": "#dde8f5", "SSP": "#ffffff", "DSP2": "#dde8f5"}


def gait_data(problem: Any, P: np.ndarray, samples: int = 40) -> dict[str, Any]:
    """Plain arrays of one step for `gait_figure`: dense samples of gait P."""
    s = problem.setup
    counts = gait.segment_samples(samples * 2)
    arr = problem.step(np.asarray(P, float)[None], counts)
    return {
        "t": arr.t[0],
        "q": arr.q[0],
        "tau": arr.tau[0],
        "zmp": arr.zmp_world[0, :, :2],
        "knots": [float(k) for k in np.ravel(gait.knots(s, float(P[0])))],
        "supports": {k: v.world_outline()[:, :2] for k, v in s.supports.items()},
        "feet": {
            "stance": _sole(s, s.stance),
            "lift_off": _sole(s, s.lift_off),
            "landing": _sole(s, s.landing),
        },
        "work": float(problem.evaluate(np.asarray(P, float)[None]).F[0, 0]),
        "work_dense": float(arr.work()[0]),
        "margin": float(arr.margin[0].min()),
        "joints": list(JOINTS),
    }


def _sole(s: gait.StepSetup, pose: gait.Pose) -> np.ndarray:
    ankle = pose.sole + pose.rotation @ np.array([0.0, 0.0, s.model.ankle_height])
    return (ankle + s.model.sole_corners() @ pose.rotation.T)[:, :2]


def gait_figure(path: str | Path, data: dict[str, Any]) -> Path:
    """Write gait.png: angles (top left), torques (bottom left), ZMP from above (right)."""
    t, q, tau = np.asarray(data["t"]), np.asarray(data["q"]), np.asarray(data["tau"])
    k = data["knots"]
    names = data["joints"]
    fig = plt.figure(figsize=(13, 7.5), dpi=110)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.6, 1.0])
    ax_q = fig.add_subplot(grid[0, 0])
    ax_t = fig.add_subplot(grid[1, 0], sharex=ax_q)
    ax_z = fig.add_subplot(grid[:, 1])
    colours = plt.get_cmap("tab10")
    for ax in (ax_q, ax_t):
        spans = ((k[0], k[1]), (k[1], k[3]), (k[3], k[4]))
        for (a, b), name in zip(spans, PHASE_COLOURS, strict=True):
            ax.axvspan(a, b, color=PHASE_COLOURS[name], zorder=0)
            if ax is ax_q:
                ax.text(
                    0.5 * (a + b),
                    1.02,
                    name,
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    fontsize=8,
                )
        ax.grid(alpha=0.3)
    for j, name in enumerate(names):
        style = "-" if name.startswith("l_") else ("--" if name.startswith("r_") else ":")
        colour = colours(j % 6) if j < 12 else colours(6 + j - 12)
        label = name if j < 6 or j >= 12 else None
        ax_q.plot(t, q[:, j], style, color=colour, lw=1.3, label=label)
        ax_t.plot(t, tau[:, j], style, color=colour, lw=1.3)
    ax_q.set_ylabel("joint angle (rad)")
    ax_q.set_title(
        "joints over one step (solid: left = stance leg, dashed: right = swing)",
        fontsize=9,
        pad=16,
    )
    ax_q.legend(ncol=4, fontsize=7, loc="lower left")
    ax_t.set_ylabel("joint torque (N m)")
    ax_t.set_xlabel("time (s)")
    for name, outline in data["feet"].items():
        closed = np.vstack([outline, outline[:1]])
        ax_z.fill(
            closed[:, 0], closed[:, 1], color="#c8c8c8" if name == "stance" else "#e6e6e6", zorder=1
        )
        ax_z.plot(closed[:, 0], closed[:, 1], color="0.4", lw=0.8, zorder=2)
    styles = {"ssp": ("C3", "-"), "dsp1": ("C0", "--"), "dsp2": ("C2", "--")}
    for name, outline in data["supports"].items():
        closed = np.vstack([outline, outline[:1]])
        c, ls = styles.get(name, ("k", "-"))
        ax_z.plot(closed[:, 0], closed[:, 1], ls, color=c, lw=1.2, label=f"support {name}")
    zmp = np.asarray(data["zmp"])
    sc = ax_z.scatter(zmp[:, 0], zmp[:, 1], c=t, cmap="viridis", s=10, zorder=3)
    ax_z.plot(zmp[:, 0], zmp[:, 1], color="k", lw=0.6, zorder=3)
    fig.colorbar(sc, ax=ax_z, label="time (s)", shrink=0.6)
    ax_z.set_aspect("equal")
    ax_z.set_xlabel("x (m), stance foot frame")
    ax_z.set_ylabel("y (m)")
    margin = data.get("margin_text") or f"{1e3 * data['margin']:.1f} mm, dense samples"
    ax_z.set_title("\n".join(textwrap.wrap(f"ZMP: least margin {margin}", 56)), fontsize=9)
    ax_z.legend(fontsize=7, loc="upper left")
    ax_z.grid(alpha=0.3)
    dense = data.get("work_dense")
    extra = f" ({dense:.2f} J sampled densely)" if dense is not None else ""
    fig.suptitle(f"Biped step: W = {data['work']:.2f} J per step{extra}", fontsize=11)
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
