"""`grasps.png`: the verified (else refined) grasps drawn on the object."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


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
