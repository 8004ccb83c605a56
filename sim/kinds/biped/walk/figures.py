"""walk.png: the terrain's height and its arrival time side by side, each with the obstacles,
the path, the footsteps and the centre of mass the walk followed."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Polygon


def walk_figure(
    path: Path, kind: Any, walked: list[list[float]], verification: dict[str, Any] | None = None
) -> None:
    """The plan on the height and arrival-time maps, the centre of mass walked, and the
    outcome in the title (green: walked to the goal; red: why not, with the fall marked)."""
    g, c = kind.ground, kind.config
    sx, sy = g.extent
    ext = (0, sx, 0, sy)
    t = np.ma.filled(kind.arrival, np.nan)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.2 * sy / max(sx, 1e-9) + 1.2), squeeze=False)
    for ax, (img, label, cmap) in zip(
        axes[0],
        ((g.heights, "height [m]", "terrain"), (t, "arrival time [s]", "viridis")),
        strict=True,
    ):
        im = ax.imshow(img, origin="lower", extent=ext, cmap=cmap, interpolation="nearest")
        fig.colorbar(im, ax=ax, label=label, shrink=0.8)
        ax.contourf(
            np.arange(g.shape[1]) * g.resolution,
            np.arange(g.shape[0]) * g.resolution,
            g.obstacle.astype(float),
            levels=[0.5, 1.5],
            colors=["k"],
            alpha=0.35,
        )
        ax.plot(kind.path[:, 0], kind.path[:, 1], c="tab:blue", lw=1.5, label="path")
        f = c.robot.foot
        corners = np.array(
            [
                [f.l_af, 0.5 * f.l_fw],
                [-f.l_ab, 0.5 * f.l_fw],
                [-f.l_ab, -0.5 * f.l_fw],
                [f.l_af, -0.5 * f.l_fw],
            ]
        )
        feet = [(kind.footsteps.start_pose, "left")]
        feet += [(s.landing, "right" if s.side == "left" else "left") for s in kind.footsteps.steps]
        for (x, y, _, yaw), side in feet:
            cs, sn = np.cos(yaw), np.sin(yaw)
            pts = np.column_stack(
                [
                    x + cs * corners[:, 0] - sn * corners[:, 1],
                    y + sn * corners[:, 0] + cs * corners[:, 1],
                ]
            )
            colour = "tab:orange" if side == "left" else "tab:cyan"
            ax.add_patch(Polygon(pts, closed=True, fill=False, ec=colour, lw=1.0))
        if walked:
            w = np.asarray(walked)
            ax.plot(w[:, 0], w[:, 1], c="tab:red", lw=1.0, label="CoM walked")
            if verification and verification.get("fell"):
                ax.plot(*w[-1, :2], "X", c="red", mec="k", ms=11, label="fell here")
        ax.plot(*c.start, "o", c="white", mec="k", label="start")
        ax.plot(*c.goal, "*", c="red", ms=12, label="goal")
        ax.set_xlim(0, sx)
        ax.set_ylim(0, sy)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=7, loc="upper right")
    n = len(kind.footsteps.steps)
    fig.suptitle(f"{c.name}: wavefront path and {n} footsteps (obstacles shaded)")
    if verification is not None:
        ok = bool(verification.get("passed"))
        words = "walked to the goal" if ok else "FAILED: " + verification.get("reason", "")
        fig.text(0.5, 0.905, f"Exudyn walk {words}", ha="center", c="tab:green" if ok else "red")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
