"""Pictures of a rover run from plain arrays (no model objects): `terrain.png`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LightSource, LinearSegmentedColormap
from matplotlib.patches import Circle

#: line styles of the paths, in the order given (then cycling)
STYLES = [
    {"color": "#d62728", "lw": 1.8},
    {"color": "#1f77b4", "lw": 1.8},
    {"color": "#ff7f0e", "lw": 1.8},
    {"color": "#9467bd", "lw": 1.8},
    {"color": "#111111", "lw": 4.0, "alpha": 0.45},
    {"color": "#08306b", "lw": 1.8, "ls": "--"},
    {"color": "#e377c2", "lw": 1.6, "ls": ":"},
]


def terrain_png(
    path: str | Path,
    heights: np.ndarray,
    resolution: float,
    rocks: np.ndarray | Sequence[Sequence[float]],
    paths: Mapping[str, np.ndarray | Sequence[Sequence[float]]],
    start: Sequence[float],
    goal: Sequence[float],
    title: str = "",
) -> None:
    """Height map (shaded relief, contours every `step` m), rocks, and the labelled paths
    ((k, 2) or (k, 3) points, m) from start to goal."""
    z = np.asarray(heights, float)
    ny, nx = z.shape
    extent = (0.0, (nx - 1) * resolution, 0.0, (ny - 1) * resolution)
    fig, ax = plt.subplots(figsize=(7.6, 6.6))
    ls = LightSource(azdeg=315, altdeg=40)
    cmap = LinearSegmentedColormap.from_list(
        "land", plt.get_cmap("terrain")(np.linspace(0.25, 1.0, 256))
    )
    lo, hi = float(z.min()), float(z.max())
    span = max(hi - lo, 1e-9)
    rgb = ls.shade(
        z, cmap=cmap, vert_exag=2.0 / resolution * 0.05, blend_mode="soft", vmin=lo, vmax=hi
    )
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="bilinear")
    step = _nice(span / 10)
    levels = np.arange(np.floor(lo / step) * step, hi + step, step)
    X, Y = np.meshgrid(np.arange(nx) * resolution, np.arange(ny) * resolution)
    ax.contour(X, Y, z, levels=levels, colors="k", linewidths=0.35, alpha=0.45)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(lo, hi))
    fig.colorbar(sm, ax=ax, shrink=0.8, label=f"height, m (contours every {step:g} m)")
    for cx, cy, r in np.asarray(rocks, float).reshape(-1, 3):
        ax.add_patch(Circle((cx, cy), r, facecolor="#7f7f7f", edgecolor="k", lw=0.6, zorder=3))
    # the first paths on top (the single-objective runs), later ones drawn under them
    for n, (label, pts) in enumerate(paths.items()):
        p = np.asarray(pts, float)
        if len(p) < 2:
            continue
        z = 4 + len(paths) - n
        ax.plot(p[:, 0], p[:, 1], label=label, zorder=z, **STYLES[n % len(STYLES)])
    ax.plot(*start, marker="o", ms=9, mfc="white", mec="k", zorder=5, ls="none", label="start")
    ax.plot(*goal, marker="*", ms=15, mfc="gold", mec="k", zorder=5, ls="none", label="goal")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x, m")
    ax.set_ylabel("y, m")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _nice(x: float) -> float:
    """1, 2 or 5 times a power of ten near x."""
    e = 10.0 ** np.floor(np.log10(max(x, 1e-12)))
    for m in (1.0, 2.0, 5.0, 10.0):
        if x <= m * e:
            return m * e
    return 10.0 * e
