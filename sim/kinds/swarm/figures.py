"""`arena.png` (top-down paths of a swarm run) and `push.png` (distance to the goal and the
active robots over time).

Both name the robots `r0, r1, ...` in the same colours, so a robot is found in one picture
from the other; both mark the capture, and `push.png` the mission's phases.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from sim.core.transforms import rot

OBJECT_EDGE = "#c0392b"
OBJECT_FILL = "#f4c7c3"
PHASE_COLOURS = {
    "approach": "#dbe9f6",
    "close_in": "#fde2c4",
    "captured": "#d9f2d9",
    "push": "#eeeeee",
    "reposition": "#f7d6e6",
    "at_goal": "#d9f2d9",
}


def robot_colour(j: int) -> str:
    return f"C{j % 10}"


@dataclass(frozen=True)
class ObstacleDrawing:
    """An obstacle's planned path (closed polyline, or one point if it stands still), its
    radius and what the legend says about its motion."""

    path: np.ndarray
    radius: float
    motion: str


def _phases(records: list[dict[str, Any]]) -> list[tuple[str, float, float]]:
    """(phase, start, end) spans of sim time, in order."""
    spans: list[tuple[str, float, float]] = []
    for r in records:
        phase, t = r.get("phase", ""), float(r["t"])
        if spans and spans[-1][0] == phase:
            spans[-1] = (phase, spans[-1][1], t)
        else:
            if spans:
                spans[-1] = (spans[-1][0], spans[-1][1], t)
            spans.append((phase, t, t))
    return spans


def _arrow_along(ax: Any, path: np.ndarray, colour: str, avoid: np.ndarray) -> None:
    """An arrow head on a polyline showing its direction of travel, placed where it is
    farthest from `avoid` (the obstacle's final disc would hide it)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if len(path) < 2 or seg.sum() <= 0:
        return
    s = np.concatenate([[0.0], np.cumsum(seg)])
    picks = [
        min(max(int(np.searchsorted(s, f * s[-1])), 1), len(path) - 1)
        for f in (0.125, 0.375, 0.625, 0.875)
    ]
    i = max(picks, key=lambda k: float(np.linalg.norm(path[k] - avoid)))
    ax.annotate(
        "",
        xy=path[i],
        xytext=path[i - 1],
        arrowprops=dict(
            arrowstyle="-|>", color=colour, lw=1.0, mutation_scale=14, shrinkA=0, shrinkB=0
        ),
    )


def arena_figure(
    records: list[dict[str, Any]],
    vertices: np.ndarray,
    radius: float,
    goal: tuple[np.ndarray, float] | None,
    obstacles: list[ObstacleDrawing] | None = None,
    caught: float | None = None,
) -> Figure | None:
    """Top-down view of a swarm run: the object's outline every few seconds and its path,
    each robot's path from its start (dashed disc, `rN`) to its end (disc with heading), the
    obstacles' planned paths with their direction, start and end, the capture, the goal."""
    if not records:
        return None
    obstacles = obstacles or []
    obj = np.array([r["object"]["pose"] for r in records])
    robots = np.array([[rb["pose"] for rb in r["robots"]] for r in records])  # (T, n, 3)
    t = np.array([r["t"] for r in records])

    # the extent of what is drawn, so the picture has no empty margins
    reach = float(np.max(np.linalg.norm(vertices, axis=1)))
    boxes = [
        (obj[:, :2].min(axis=0) - reach, obj[:, :2].max(axis=0) + reach),
        (robots[:, :, :2].min(axis=(0, 1)) - radius, robots[:, :, :2].max(axis=(0, 1)) + radius),
    ]
    boxes += [
        (ob.path.min(axis=0) - ob.radius, ob.path.max(axis=0) + ob.radius) for ob in obstacles
    ]
    if goal is not None:
        boxes.append((goal[0] - goal[1], goal[0] + goal[1]))
    margin = 0.05 + 3.0 * radius  # room for the robots' labels
    lo = np.min([b[0] for b in boxes], axis=0) - margin
    hi = np.max([b[1] for b in boxes], axis=0) + margin
    span = hi - lo
    width = 7.0
    height = float(np.clip(width * span[1] / span[0], 3.2, 9.0)) + 0.4
    fig, ax = plt.subplots(figsize=(width, height), layout="constrained")

    every = max(float(np.round(t[-1] / 6, 1)), 0.1)
    marks = np.searchsorted(t, np.arange(0.0, t[-1] + 1e-9, every))
    for i in sorted(set(marks.tolist()) | {len(t) - 1}):
        x, y, th = obj[min(i, len(t) - 1)]
        w = vertices @ rot(th).T + [x, y]
        closed = np.vstack([w, w[:1]])
        last = i == len(t) - 1
        ax.fill(
            closed[:, 0],
            closed[:, 1],
            color=OBJECT_FILL,
            alpha=0.9 if last else 0.25,
            ec=OBJECT_EDGE,
            lw=1.2 if last else 0.5,
        )
    ax.plot(
        obj[:, 0], obj[:, 1], c=OBJECT_EDGE, lw=1.8, label=f"object path, outline every {every:g} s"
    )
    ax.plot(*obj[0, :2], "s", c=OBJECT_EDGE, ms=6, label="object start")
    if caught is not None:
        k = int(np.searchsorted(t, caught))
        ax.plot(*obj[min(k, len(t) - 1), :2], "*", c="gold", mec="k", ms=14, zorder=5)
        ax.plot([], [], "*", c="gold", mec="k", ms=10, label=f"captured at {caught:.1f} s")

    for j in range(robots.shape[1]):
        c = robot_colour(j)
        ax.plot(robots[:, j, 0], robots[:, j, 1], lw=0.9, c=c, alpha=0.85)
        x0, y0, _ = robots[0, j]
        ax.add_patch(plt.Circle((x0, y0), radius, fill=False, ec=c, lw=0.9, ls="--"))
        ax.text(x0, y0 + 1.3 * radius, f"r{j}", color=c, fontsize=8, ha="center", va="bottom")
        x, y, th = robots[-1, j]
        ax.add_patch(plt.Circle((x, y), radius, fill=True, fc="white", ec=c, lw=1.2, zorder=4))
        ax.plot([x, x + radius * np.cos(th)], [y, y + radius * np.sin(th)], c=c, lw=1.2, zorder=4)
        # the label points away from the object's final centre, out of the crowd
        out = np.array([x, y]) - obj[-1, :2]
        out = out / (np.linalg.norm(out) or 1.0)
        lx, ly = np.array([x, y]) + 2.4 * radius * out
        ax.text(lx, ly, f"r{j}", color=c, fontsize=8, ha="center", va="center", weight="bold")
    ax.plot([], [], c="0.3", lw=0.9, label="robot paths: start (dashed disc) to end")

    for k, ob in enumerate(obstacles):
        first = records[0]["obstacles"][k]["position"]
        final = records[-1]["obstacles"][k]["position"]
        if len(ob.path) > 1:
            ax.plot(ob.path[:, 0], ob.path[:, 1], c="0.45", ls="--", lw=0.9)
            _arrow_along(ax, ob.path, "0.45", np.asarray(final, float))
        ax.add_patch(plt.Circle(first, ob.radius, fc="none", ec="0.5", ls=":", lw=1.0))
        ax.add_patch(plt.Circle(final, ob.radius, color="0.6", alpha=0.9))
        ax.text(*final, str(k), ha="center", va="center", fontsize=8, color="white")
        ax.plot([], [], c="0.45", ls="--", lw=0.9, label=f"obstacle {k}: {ob.motion}")
    if obstacles:
        ax.plot(
            [],
            [],
            "o",
            mfc="none",
            mec="0.5",
            ls="none",
            label="obstacle start (dotted), end (grey)",
        )
    if goal is not None:
        ax.add_patch(plt.Circle(goal[0], goal[1], fill=False, ec="tab:green", lw=1.5))
        ax.plot(*goal[0], "x", c="tab:green", ms=8, label=f"goal (± {goal[1]:g} m)")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, frameon=False)
    ax.set_title(f"arena, {t[-1]:.1f} s of sim time", fontsize=10)
    return fig


def arena(path: Path, *args: Any, **kwargs: Any) -> None:
    """Write `arena_figure(...)` to `path` (nothing if there is nothing to draw)."""
    fig = arena_figure(*args, **kwargs)
    if fig is not None:
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)


def push_progress_figure(
    records: list[dict[str, Any]],
    tolerance: float | None = None,
    caught: float | None = None,
) -> Figure | None:
    """Distance to the goal and the active robots over time (the lecture's zig-zag), on the
    mission's phases (shaded, named above), with the capture marked."""
    recs = [r for r in records if "distance_to_goal" in r]
    if not recs:
        return None
    t = np.array([r["t"] for r in recs])
    d = np.array([r["distance_to_goal"] for r in recs])
    active = np.array([[rb["active"] for rb in r["robots"]] for r in recs], dtype=bool)
    fig, (a1, a2) = plt.subplots(
        2,
        1,
        figsize=(7.5, 4.8),
        sharex=True,
        gridspec_kw={"height_ratios": [2, 1]},
        layout="constrained",
    )
    spans = _phases(recs)
    for phase, start, end in spans:
        for ax in (a1, a2):
            ax.axvspan(start, end, color=PHASE_COLOURS.get(phase, "#f4f4f4"), lw=0, zorder=0)
        if end > start:
            near_end = 0.5 * (start + end) > t[-1] - 0.04 * (t[-1] - t[0])
            a1.text(
                end if near_end else 0.5 * (start + end),
                1.01,
                phase.replace("_", " "),
                transform=a1.get_xaxis_transform(),
                ha="right" if near_end else "center",
                va="bottom",
                fontsize=7,
                clip_on=False,
            )
    for _, _, end in spans[:-1]:
        a1.axvline(end, c="0.5", lw=0.6, ls=":")
    if caught is not None:
        for ax in (a1, a2):
            ax.axvline(caught, c="k", lw=1.0, ls="--")
        a1.annotate(
            f"captured at {caught:.1f} s",
            (caught, float(np.max(d))),
            xytext=(4, -2),
            textcoords="offset points",
            fontsize=7.5,
            va="top",
        )
    a1.plot(t, d, c="tab:blue", zorder=3)
    if tolerance is not None:
        a1.axhline(
            tolerance, c="tab:green", lw=0.9, ls="--", label=f"goal tolerance {tolerance:g} m"
        )
        a1.legend(fontsize=7, loc="upper right")
    a1.set_ylabel("distance to goal [m]")
    a1.set_ylim(bottom=0)
    a1.grid(alpha=0.3)
    for j in range(active.shape[1]):
        a2.fill_between(
            t, j - 0.4, j + 0.4, where=active[:, j], step="post", color=robot_colour(j), zorder=3
        )
    a2.set_yticks(range(active.shape[1]), [f"r{j}" for j in range(active.shape[1])])
    a2.set_ylim(-0.6, active.shape[1] - 0.4)
    a2.set_xlabel("sim time [s]")
    a2.set_ylabel("pushing")
    a2.set_xlim(t[0], t[-1])
    return fig


def push_progress(path: Path, *args: Any, **kwargs: Any) -> None:
    """Write `push_progress_figure(...)` to `path` (nothing if there is nothing to draw)."""
    fig = push_progress_figure(*args, **kwargs)
    if fig is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
