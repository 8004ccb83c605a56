"""PNG figures for the run folder: Pareto front, convergence, the chosen grasps."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

LABELS = {
    "moment_sum": "sum of moments |M_cw|+|M_ccw| [m]",
    "angle_sum": "sum of force-line angles [deg]",
    "triangle_area": "contact triangle area [m²]",
    "force_focus": "force focus distance to CG [m]",
}


def _shown(name: str, values: np.ndarray) -> np.ndarray:
    return np.degrees(values) if name == "angle_sum" else values


def pareto(path: Path, names: list[str], solutions: list[dict[str, Any]]) -> None:
    """Every objective pair; GA front in blue, refined in red, verified ringed."""
    pairs = list(itertools.combinations(range(len(names)), 2))
    if names[:2] == ["moment_sum", "angle_sum"]:
        pairs = [(1, 0)]  # as in the lecture: sum of angles against sum of moments
    fig, axes = plt.subplots(1, len(pairs), figsize=(5.5 * len(pairs), 4.5), squeeze=False)
    for ax, (i, j) in zip(axes[0], pairs, strict=True):
        for stage, style in (
            ("ga", dict(c="tab:blue", s=18)),
            ("refined", dict(c="tab:red", s=40, marker="^")),
        ):
            rows = [s for s in solutions if s["stage"] == stage and s["feasible"]]
            if not rows:
                continue
            x = _shown(names[i], np.array([r["objectives"][names[i]] for r in rows]))
            y = _shown(names[j], np.array([r["objectives"][names[j]] for r in rows]))
            ax.scatter(x, y, label=f"{stage} ({len(rows)})", **style)
        ver = [s for s in solutions if s.get("verification")]
        if ver:
            x = _shown(names[i], np.array([r["objectives"][names[i]] for r in ver]))
            y = _shown(names[j], np.array([r["objectives"][names[j]] for r in ver]))
            ok = np.array([r["verification"]["passed"] for r in ver])
            ax.scatter(
                x[ok], y[ok], s=120, facecolors="none", edgecolors="green", label="verified: holds"
            )
            if (~ok).any():
                ax.scatter(x[~ok], y[~ok], s=120, marker="x", c="black", label="verified: fails")
        ax.set_xlabel(LABELS.get(names[i], names[i]))
        ax.set_ylabel(LABELS.get(names[j], names[j]))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Pareto front")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def convergence(path: Path, history: list[dict[str, Any]]) -> None:
    """Best value of each objective and the hypervolume, per generation."""
    if not history:
        return
    names = history[0]["objectives"]
    gens = np.array([h["generation"] for h in history])
    n = len(names) + 1
    fig, axes = plt.subplots(1, n, figsize=(3.6 * n, 3.2))
    for ax, name in zip(axes, names, strict=False):
        vals = np.array([h["best"].get(name, np.nan) for h in history], dtype=float)
        ax.plot(gens, _shown(name, vals))
        ax.set_title(f"best {name}", fontsize=9)
        ax.set_xlabel("generation")
        ax.grid(alpha=0.3)
    hv = np.array([h.get("hypervolume") or np.nan for h in history], dtype=float)
    axes[-1].plot(gens, hv, c="tab:purple")
    axes[-1].set_title("hypervolume", fontsize=9)
    axes[-1].set_xlabel("generation")
    axes[-1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def grasps(path: Path, solutions: list[dict[str, Any]], scene: dict[str, Any]) -> None:
    """The verified (else refined) grasps drawn on the object, with force-line directions."""
    chosen = [s for s in solutions if s.get("verification")] or [
        s for s in solutions if s["stage"] == "refined"
    ]
    chosen = chosen[:6]
    if not chosen or "object" not in scene:
        return
    verts = np.array(scene["object"]["vertices"])
    cg = np.array(scene["object"]["centroid"])
    size = float(np.ptp(verts, axis=0).max())
    fig, axes = plt.subplots(1, len(chosen), figsize=(3.4 * len(chosen), 3.4), squeeze=False)
    for ax, sol in zip(axes[0], chosen, strict=True):
        closed = np.vstack([verts, verts[:1]])
        ax.fill(closed[:, 0], closed[:, 1], color="#f4c7c3", ec="#c0392b")
        ax.plot(*cg, "k+", ms=10)
        for c in sol["contacts"]:
            p, nrm = np.array(c["point"]), np.array(c["normal"])
            ax.plot(*p, "o", c="tab:blue", ms=7)
            tail = p - 0.25 * size * nrm
            ax.annotate("", xy=p, xytext=tail, arrowprops=dict(arrowstyle="->", color="tab:blue"))
        ver = sol.get("verification")
        verdict = "" if not ver else ("holds" if ver["passed"] else "FAILS")
        obj = ", ".join(
            f"{k.replace('_', ' ')} {v:.3g}" if k != "angle_sum" else f"angle sum {v:.3g} rad"
            for k, v in sol["objectives"].items()
        )
        ax.set_title(f"{sol['stage']} {verdict}\n{obj}", fontsize=7)
        ax.set_aspect("equal")
        ax.axis("off")
        pad = 0.3 * size
        ax.set_xlim(verts[:, 0].min() - pad, verts[:, 0].max() + pad)
        ax.set_ylim(verts[:, 1].min() - pad, verts[:, 1].max() + pad)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        w = vertices @ rot.T + [x, y]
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


def write_all(
    run_dir: Path, kind, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
) -> None:
    """The run folder's pictures: the front (two or more objectives), convergence, and the
    kind's own view (grasps on the object; the arena and push progress for the swarm kinds)."""
    problem = kind.problem
    if problem is not None and len(problem.objectives) >= 2:
        pareto(run_dir / "pareto.png", [o.name for o in problem.objectives], solutions)
    convergence(run_dir / "convergence.png", history)
    if hasattr(kind, "write_pictures"):  # a kind that draws its own view
        kind.write_pictures(run_dir, solutions)
        return
    if kind.config.kind == "grasp":
        grasps(run_dir / "grasps.png", solutions, kind.describe())
        return
    records = getattr(kind, "last_records", None) or []
    verts = kind.config.object.vertices
    arena(run_dir / "arena.png", records, verts, kind.config.robots.radius, kind._goal())
    push_progress(run_dir / "push.png", records)
