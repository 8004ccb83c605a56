"""The biped's least ZMP margin is two numbers (the GA's samples, IPOPT's dense ones): the
summary and gait.png both give both, each with its sample count, in the same words."""

from __future__ import annotations

import matplotlib.axes
import numpy as np

from sim.core import registry
from sim.core.scenario import parse_scenario
from sim.kinds.biped import gait


def _kind():
    config = parse_scenario("name: t\nkind: biped\n", overrides=["verify.solutions=0"])
    return registry.kind_class("biped")(config), config


def _solution(kind, config) -> dict:
    lo, hi = gait.bounds(gait.make_setup(config), config)
    P = lo + 0.5 * (hi - lo)
    sol = kind.problem.decode(P) | {"stage": "ga", "feasible": True}
    sol["objectives"] = {"work": sol["work"]}
    return sol


def test_summary_and_gait_png_give_both_margins_with_their_samples(tmp_path, monkeypatch):
    kind, config = _kind()
    sol = _solution(kind, config)
    n = sum(kind.problem.setup.samples)
    m = n * config.gait.dense_factor
    ga, dense = 1e3 * sol["zmp_margin"], 1e3 * sol["zmp_margin_dense"]
    want = f"{ga:.1f} mm at the GA's {n} samples, {dense:.1f} mm at {m} dense samples"
    rows = {
        r[0]: r[1]
        for t in kind.summary({"scenario": "t", "seed": 1, "solutions": [sol]})
        for r in t.rows
    }
    assert rows["ZMP margin"] == want
    titles: list[str] = []
    real = matplotlib.axes.Axes.set_title
    monkeypatch.setattr(
        matplotlib.axes.Axes,
        "set_title",
        lambda ax, text, *a, **kw: (titles.append(text), real(ax, text, *a, **kw))[1],
    )
    kind.figures(tmp_path, [sol], [])
    zmp = [t for t in titles if t.startswith("ZMP")]
    assert len(zmp) == 1 and " ".join(zmp[0].split()) == f"ZMP: least margin {want}"
    assert not np.isclose(ga, dense)  # two different numbers: why both are named
