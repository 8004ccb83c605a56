"""sweep.png: the best objectives of a sweep against each swept parameter (one panel per pair);
feasible points as dots coloured by the next parameter, points without a feasible solution
as grey crosses at the foot of the panel, failed and invalid ones counted in the title.
Objectives are labelled and scaled as every other chart shows them (`sim.core.kind.Axis`:
radians in degrees), from the points' result.json `objectives`."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from sim.core.kind import Axis
from sim.core.problem import Objective


def _numeric(values: list[Any]) -> np.ndarray | None:
    try:
        arr = np.array([np.nan if v is None else float(v) for v in values], float)
    except (TypeError, ValueError):
        return None
    return arr


def _axes(objectives: list[dict[str, Any]] | None) -> dict[str, Axis]:
    out = {}
    for o in objectives or []:
        objective = Objective(
            o["name"], o.get("sense", "min"), o.get("unit", ""), o.get("label", "")
        )
        out[f"best.{o['name']}"] = Axis.of(objective)
    return out


def sweep_figure(
    path: Path,
    rows: list[dict[str, Any]],
    params: list[str],
    objectives: list[dict[str, Any]] | None = None,
) -> None:
    fig = figure(rows, params, objectives)
    if fig is not None:
        fig.savefig(path, dpi=100)
        plt.close(fig)


def figure(
    rows: list[dict[str, Any]],
    params: list[str],
    objectives: list[dict[str, Any]] | None = None,
) -> Figure | None:
    """The sweep's figure (None when there is nothing to draw)."""
    axes_of = _axes(objectives)
    objectives = sorted({k for r in rows for k in r if k.startswith("best.")})
    if not objectives or not params:
        return None
    ok = [r for r in rows if r.get("status") == "ok"]
    bad = len(rows) - len(ok)
    n_obj, n_par = len(objectives), len(params)
    fig, axes = plt.subplots(
        n_obj, n_par, figsize=(4.2 * n_par, 3.4 * n_obj), squeeze=False, constrained_layout=True
    )
    for i, obj in enumerate(objectives):
        axis = axes_of.get(obj)
        y = _numeric([r.get(obj) for r in ok])
        if y is not None and axis is not None:
            y = y * axis.scale
        for j, par in enumerate(params):
            ax = axes[i][j]
            x = _numeric([r.get(par) for r in ok])
            if x is None:  # words: categories in order of appearance
                cats = list(dict.fromkeys(str(r.get(par)) for r in ok))
                x = np.array([cats.index(str(r.get(par))) for r in ok], float)
                ax.set_xticks(range(len(cats)), cats)
            has = np.isfinite(y) if y is not None else np.zeros(len(ok), bool)
            other = params[(j + 1) % n_par] if n_par > 1 else None
            c = _numeric([r.get(other) for r in ok]) if other else None
            if has.any():
                kw: dict[str, Any] = {"s": 22}
                if c is not None and np.isfinite(c[has]).all():
                    kw |= {"c": c[has], "cmap": "viridis"}
                sc = ax.scatter(x[has], y[has], **kw)
                if "c" in kw:
                    fig.colorbar(sc, ax=ax, label=other, shrink=0.8)
                lo = float(np.nanmin(y[has]))
            else:
                lo = 0.0
            if (~has).any():
                ax.scatter(
                    x[~has],
                    np.full((~has).sum(), lo),
                    marker="x",
                    c="0.5",
                    label="no feasible solution",
                )
                ax.legend(fontsize=7)
            ax.set_xlabel(par)
            ax.set_ylabel(f"best {axis.title}" if axis else f"best {obj[5:]}")
            ax.grid(alpha=0.3)
    title = f"sweep: {len(ok)} points ok"
    if bad:
        title += f", {bad} failed or invalid"
    fig.suptitle(title)
    return fig
