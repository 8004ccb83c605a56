"""PNG figures every kind gets in its run folder: the Pareto front and the convergence (the kind
adds its own through `Kind.figures`)."""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from sim.core import interrupt
from sim.core.kind import Kind
from sim.core.problem import Objective


def shown(objective: Objective, values: np.ndarray) -> np.ndarray:
    """Values as pictures show them: angles (unit rad) in degrees, the rest in SI units."""
    values = np.asarray(values, dtype=float)
    return np.degrees(values) if objective.unit == "rad" else values


def axis_label(objective: Objective) -> str:
    unit = {"rad": "deg", "m^2": "m²", "m^3": "m³"}.get(objective.unit, objective.unit)
    text = objective.label or objective.name.replace("_", " ")
    return f"{text} [{unit}]" if unit else text


def pareto_figure(
    objectives: Sequence[Objective],
    solutions: list[dict[str, Any]],
    axes_names: tuple[str, str] | None = None,
) -> Figure | None:
    """The given (x, y) objective pair, else every pair; GA front in blue, refined in red,
    verified ringed."""
    names = [o.name for o in objectives]
    if axes_names is not None:
        pairs = [(names.index(axes_names[0]), names.index(axes_names[1]))]
    else:
        pairs = list(itertools.combinations(range(len(names)), 2))
    cols = min(3, len(pairs))  # at most three a row: six pairs of four objectives in 3 x 2
    rows = -(-len(pairs) // cols)
    fig, grid = plt.subplots(rows, cols, figsize=(5.5 * cols, 4.5 * rows), squeeze=False)
    for ax in grid.ravel()[len(pairs) :]:
        ax.set_visible(False)
    axes = [grid.ravel()[: len(pairs)]]

    def xy(rows: list[dict[str, Any]], i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        x = shown(objectives[i], np.array([r["objectives"][names[i]] for r in rows]))
        y = shown(objectives[j], np.array([r["objectives"][names[j]] for r in rows]))
        return x, y

    for ax, (i, j) in zip(axes[0], pairs, strict=True):
        for stage, style in (
            ("exact", dict(edgecolors="0.55", s=70, marker="s", facecolors="none", linewidths=0.8)),
            ("ga", dict(c="tab:blue", s=18)),
            ("refined", dict(c="tab:red", s=40, marker="^")),
        ):
            rows = [s for s in solutions if s["stage"] == stage and s["feasible"]]
            if rows:
                ax.scatter(*xy(rows, i, j), label=f"{stage} ({len(rows)})", **style)
        for n, sol in enumerate(solutions):  # name the rows of the summary table
            if sol["feasible"] and (sol["stage"] == "refined" or sol.get("verification")):
                x, y = xy([sol], i, j)
                ax.annotate(
                    f"#{n}", (x[0], y[0]), xytext=(6, -10), textcoords="offset points", fontsize=7
                )
        ver = [s for s in solutions if s.get("verification")]
        if ver:
            x, y = xy(ver, i, j)
            verdict = [r["verification"].get("passed") for r in ver]  # None: no verdict
            ok = np.array([v is True for v in verdict])
            bad = np.array([v is False for v in verdict])
            rest = ~(ok | bad)
            for mask, style in (
                (ok, dict(facecolors="none", edgecolors="green", label="physics check passed")),
                (bad, dict(marker="x", c="red", label="physics check FAILED")),
                (rest, dict(facecolors="none", edgecolors="0.3", label="simulated")),
            ):
                if mask.any():
                    ax.scatter(x[mask], y[mask], s=120, **style)
        ax.set_xlabel(axis_label(objectives[i]))
        ax.set_ylabel(axis_label(objectives[j]))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Pareto front (# = row of the summary table)")
    fig.tight_layout()
    return fig


def pareto(path: Path, *args: Any, **kwargs: Any) -> None:
    """Write `pareto_figure(...)` to `path` (nothing if there is nothing to draw)."""
    fig = pareto_figure(*args, **kwargs)
    if fig is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)


def _hv_unit(objectives: Sequence[Objective]) -> str:
    units = [{"m^2": "m²", "m^3": "m³"}.get(o.unit, o.unit) for o in objectives]
    return "·".join(u for u in units if u)


def convergence_figure(
    objectives: Sequence[Objective], history: list[dict[str, Any]]
) -> Figure | None:
    """Best value of each objective per generation, and for several objectives the
    hypervolume of the feasible front (one objective has no front to measure)."""
    if not history:
        return None
    gens = np.array([h["generation"] for h in history])
    hv = np.array([np.nan if h.get("hypervolume") is None else h["hypervolume"] for h in history])
    with_hv = len(objectives) > 1 and bool(np.isfinite(hv).any())
    n = len(objectives) + with_hv
    fig, axes = plt.subplots(
        1, n, figsize=(3.7 * n + 0.6, 3.3), layout="constrained", squeeze=False
    )
    for ax, objective in zip(axes[0], objectives, strict=False):
        vals = np.array([h["best"].get(objective.name, np.nan) for h in history], dtype=float)
        marker = "o" if len(gens) < 30 else None
        text = objective.label or objective.name.replace("_", " ")
        cv = np.array([h.get("cv_min", np.nan) for h in history], dtype=float)
        if not np.isfinite(vals).any() and np.isfinite(cv).any():
            # no feasible value to show: the GA's progress is how close it came to feasible
            ax.plot(gens, cv, marker=marker, ms=3, c="tab:orange")
            ax.set_title(
                f"no feasible solution in {len(gens)} generation(s):\n"
                "least constraint violation (0 = feasible)",
                fontsize=8.5,
            )
            ax.set_ylabel("constraint violation [sum of excesses]", fontsize=8)
            continue
        ax.plot(gens, shown(objective, vals), marker=marker, ms=3)
        if not np.isfinite(vals).any():  # say why the panel is empty instead of bare axes
            _say(ax, f"no feasible solution\nin {len(gens)} generation(s)")
        elif len(gens) == 1:
            _say(ax, "one generation only\n(nothing to converge)", y=0.2)
        ax.set_title(f"best {text}\n({objective.sense}imised)", fontsize=8.5)
        ax.set_ylabel(axis_label(objective), fontsize=8)
    if with_hv:
        last = axes[0][-1]
        last.plot(gens, hv, c="tab:purple")
        last.set_title(
            "hypervolume of the feasible front\n(grows as the front improves)", fontsize=8.5
        )
        unit = _hv_unit(objectives)
        last.set_ylabel(f"hypervolume [{unit}]" if unit else "hypervolume", fontsize=8)
    for ax in axes[0]:
        ax.set_xlabel("generation", fontsize=8)
        ax.tick_params(labelsize=7.5)
        ax.grid(alpha=0.3)
    fig.suptitle("GA convergence", fontsize=10)
    return fig


def _say(ax: Any, text: str, y: float = 0.5) -> None:
    ax.text(0.5, y, text, transform=ax.transAxes, ha="center", va="center", fontsize=9, c="0.35")


def convergence(path: Path, *args: Any, **kwargs: Any) -> None:
    """Write `convergence_figure(...)` to `path` (nothing if there is nothing to draw)."""
    fig = convergence_figure(*args, **kwargs)
    if fig is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)


def early_pictures(
    run_dir: Path, objectives: Sequence[Objective], history: list[dict[str, Any]]
) -> list[Callable[[], None]]:
    """The pictures drawn from the GA alone (convergence): `tools.pictures` draws them while
    the run refines and simulates."""
    return [lambda: convergence(run_dir / "convergence.png", objectives, history)]


def late_pictures(
    run_dir: Path, kind: Kind, solutions: list[dict[str, Any]], history: list[dict[str, Any]]
) -> list[Callable[[], None]]:
    """The pictures that need the simulated solutions: the front (two or more objectives)
    and the kind's own (`Kind.figures`)."""
    problem = kind.problem
    jobs: list[Callable[[], None]] = []
    if problem is not None and len(problem.objectives) >= 2:
        jobs.append(
            lambda: pareto(run_dir / "pareto.png", problem.objectives, solutions, kind.pareto_axes)
        )
    jobs.append(lambda: kind.figures(run_dir, solutions, history))
    return jobs


def write_all(
    run_dir: Path,
    kind: Kind,
    solutions: list[dict[str, Any]],
    history: list[dict[str, Any]],
    progress: Callable[[str, int, int], None] | None = None,
) -> None:
    """The run folder's pictures: the front (two or more objectives), convergence, and the
    kind's own (`Kind.figures`); Ctrl-C is taken between pictures."""
    problem = kind.problem
    jobs: list[Callable[[], None]] = []
    if problem is not None:
        jobs += early_pictures(run_dir, problem.objectives, history)
    jobs += late_pictures(run_dir, kind, solutions, history)
    report = progress or (lambda stage, done, total: None)
    report("plots", 0, len(jobs))
    for n, job in enumerate(jobs):
        interrupt.check("pictures")
        job()
        report("plots", n + 1, len(jobs))
    interrupt.check("pictures")
