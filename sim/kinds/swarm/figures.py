"""`arena.png` (top-down paths of a swarm run) and `push.png` (distance to the goal and the
active robots over time)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from sim.core.transforms import rot


def arena(
    path: Path,
    records: list[dict[str, Any]],
    vertices: np.ndarray,
    radius: float,
    goal: tuple[np.ndarray, float] | None,
) -> None:
    """Top-down view of a swarm run: object outline every few seconds, object, robot and
    obstacle paths, robots at the end, the goal."""
    if not records:
        return
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    obj = np.array([r["object"]["pose"] for r in records])
    robots = np.array([[rb["pose"] for rb in r["robots"]] for r in records])  # (T, n, 3)
    t = np.array([r["t"] for r in records])
    marks = np.searchsorted(t, np.arange(0.0, t[-1] + 1e-9, max(t[-1] / 6, 1e-9)))
    for i in sorted(set(marks.tolist()) | {len(t) - 1}):
        x, y, th = obj[min(i, len(t) - 1)]
        w = vertices @ rot(th).T + [x, y]
        closed = np.vstack([w, w[:1]])
        last = i == len(t) - 1
        ax.fill(
            closed[:, 0],
            closed[:, 1],
            color="#f4c7c3",
            alpha=0.9 if last else 0.25,
            ec="#c0392b",
            lw=1.2 if last else 0.5,
        )
    ax.plot(obj[:, 0], obj[:, 1], c="#c0392b", lw=1.5, label="object")
    for j in range(robots.shape[1]):
        ax.plot(robots[:, j, 0], robots[:, j, 1], lw=0.8, alpha=0.8)
        x, y, th = robots[-1, j]
        ax.add_patch(plt.Circle((x, y), radius, fill=False, ec="k", lw=0.8))
        ax.plot([x, x + radius * np.cos(th)], [y, y + radius * np.sin(th)], c="k", lw=0.8)
    for k in range(len(records[0]["obstacles"])):
        p = np.array([r["obstacles"][k]["position"] for r in records])
        ax.plot(p[:, 0], p[:, 1], c="0.5", ls="--", lw=0.8)
        ax.add_patch(plt.Circle(p[-1], records[-1]["obstacles"][k]["radius"], color="0.6"))
    if goal is not None:
        ax.add_patch(plt.Circle(goal[0], goal[1], fill=False, ec="tab:green", lw=1.5))
        ax.plot(*goal[0], "x", c="tab:green", ms=8, label="goal")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"arena, {t[-1]:.1f} s of sim time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def push_progress(path: Path, records: list[dict[str, Any]]) -> None:
    """Distance to the goal and the active robots over time (the lecture's zig-zag)."""
    recs = [r for r in records if "distance_to_goal" in r]
    if not recs:
        return
    t = np.array([r["t"] for r in recs])
    d = np.array([r["distance_to_goal"] for r in recs])
    active = np.array([[rb["active"] for rb in r["robots"]] for r in recs], dtype=bool)
    fig, (a1, a2) = plt.subplots(
        2, 1, figsize=(7, 4.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    a1.plot(t, d)
    a1.set_ylabel("distance to goal [m]")
    a1.grid(alpha=0.3)
    for j in range(active.shape[1]):
        on = active[:, j]
        a2.fill_between(t, j - 0.4, j + 0.4, where=on, step="post", color="tab:orange")
    a2.set_yticks(range(active.shape[1]), [f"r{j}" for j in range(active.shape[1])])
    a2.set_xlabel("sim time [s]")
    a2.set_ylabel("active")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
