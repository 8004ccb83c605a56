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


def write_all(
    run_dir: Path,
    problem,
    solutions: list[dict[str, Any]],
    history: list[dict[str, Any]],
    scene: dict[str, Any],
) -> None:
    names = [o.name for o in problem.objectives]
    pareto(run_dir / "pareto.png", names, solutions)
    convergence(run_dir / "convergence.png", history)
    grasps(run_dir / "grasps.png", solutions, scene)
