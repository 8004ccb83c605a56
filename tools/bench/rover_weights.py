"""Issue 21: the lecture's weight table over several GA seeds, raw and normalised by the
forces' sizes.

The weights multiply forces of very different sizes (F_att is zeta, F_grad the sine of a
tilt, F_rep and F_tan zero away from rocks), so w_i alone does not say how much force i
steers the path. The normalised weight is w_i * mean|F_i| / sum_j w_j * mean|F_j|, with
mean|F_i| the unweighted force's mean size along the chosen path: each force's share of the
steering.

    python -m tools.bench.rover --weights [--weights-scenarios rover_hills,rover_craters]
"""

from __future__ import annotations

import json
import time
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np

from optim.ga import run_ga
from optim.single import SingleObjective
from sim.core.scenario import parse_scenario
from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.field import PotentialField
from sim.kinds.rover.problem import WEIGHT_NAMES, RoverProblem

ROOT = Path(__file__).resolve().parents[2]
#: the lecture's order: attractive, gradient, repulsive, tangential
LECTURE_ORDER = ("w1", "w4", "w2", "w3")


def normalised_weights(w: np.ndarray, magnitudes: np.ndarray) -> np.ndarray:
    """w_i * m_i / sum_j w_j * m_j (each force's share of the steering); zeros if all vanish."""
    s = np.asarray(w, float) * np.asarray(magnitudes, float)
    total = s.sum()
    return s / total if total > 0 else np.zeros_like(s)


def force_magnitudes(field: PotentialField, path: np.ndarray) -> np.ndarray:
    """Mean size of each unweighted force (att, rep, tan, grad) at the path's points (the
    last, the goal, left out), with the heading the rover had arriving at each point (the
    goal's direction at the start), as in the rollout."""
    path = np.asarray(path, float)[:, :2]
    q = path[:-1]
    d = np.diff(path, axis=0)
    e = np.empty_like(q)
    d0 = field.goal - path[0]
    e[0] = d0 / np.linalg.norm(d0)
    e[1:] = d[:-1] / np.maximum(np.linalg.norm(d[:-1], axis=1), 1e-12)[:, None]
    F = field.forces(q, e)  # (4, P, 2)
    return np.linalg.norm(F, axis=2).mean(axis=1)


def order_holds(w: dict[str, float], order: tuple[str, ...] = LECTURE_ORDER) -> dict[str, bool]:
    """The lecture's trend: `full` w1 > w4 > w2 > w3; `top_two` w1 largest, w4 next."""
    v = [w[k] for k in order]
    return {
        "full": all(a > b for a, b in pairwise(v)),
        "top_two": v[0] > max(v[1:]) and v[1] > max(v[2:]),
    }


def _stats(rows: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    a = np.array([[r[k] for k in WEIGHT_NAMES] for r in rows])
    return {
        "mean": dict(zip(WEIGHT_NAMES, a.mean(axis=0).tolist(), strict=True)),
        "std": dict(zip(WEIGHT_NAMES, a.std(axis=0, ddof=1).tolist(), strict=True)),
    }


def _share(w: dict[str, float]) -> dict[str, float]:
    total = sum(w.values())
    return {k: v / total for k, v in w.items()}


def weight_table(scenario: str, seeds: range, objectives: list[str]) -> dict[str, Any]:
    """Per objective and GA seed (the scenario's own budget, no Exudyn): the best weights, raw
    and normalised, the objective's value, feasibility, the order checks; then mean and std."""
    path = ROOT / "scenarios" / f"{scenario}.yaml"
    cfg = parse_scenario(path.read_text(), scenario)
    assert isinstance(cfg, RoverConfig)
    problem = RoverProblem(cfg)
    out: dict[str, Any] = {"scenario": scenario, "terrain_seed": cfg.seed, "objectives": {}}
    for name in objectives:
        j = problem.names.index(name)
        rows = []
        for seed in seeds:
            c = time.process_time()
            ga = run_ga(
                SingleObjective(problem, j),
                population=cfg.ga.population,
                generations=cfg.ga.generations,
                seed=seed,
            )
            x = ga.X[0]  # as the runner's lecture table takes it
            ro, _ = problem.judge(x[None])
            ev = problem.evaluate(x[None])
            mags = force_magnitudes(problem.field, ro.path(0))
            wn = normalised_weights(x, mags)
            raw = dict(zip(WEIGHT_NAMES, x.tolist(), strict=True))
            norm = dict(zip(WEIGHT_NAMES, wn.tolist(), strict=True))
            rows.append(
                {
                    "ga_seed": seed,
                    "value": float(ev.F[0, j]),
                    "feasible": bool(ev.feasible[0]),
                    "raw": raw,
                    "mean_force": dict(zip(WEIGHT_NAMES, mags.tolist(), strict=True)),
                    "normalised": norm,
                    "order_raw": order_holds(raw),
                    "order_normalised": order_holds(norm),
                    "cpu_s": time.process_time() - c,
                }
            )
            print(json.dumps({"scenario": scenario, "objective": name} | rows[-1]), flush=True)
        out["objectives"][name] = {
            "rows": rows,
            "raw": _stats([r["raw"] for r in rows]),
            # the path follows F / |F|: only the weights' ratios matter, so their scale is free
            "raw_share": _stats([_share(r["raw"]) for r in rows]),
            "normalised": _stats([r["normalised"] for r in rows]),
            "mean_force": _stats([r["mean_force"] for r in rows]),
            "full_order_raw": sum(r["order_raw"]["full"] for r in rows),
            "full_order_normalised": sum(r["order_normalised"]["full"] for r in rows),
            "top_two_raw": sum(r["order_raw"]["top_two"] for r in rows),
            "top_two_normalised": sum(r["order_normalised"]["top_two"] for r in rows),
        }
    return out


def run(scenarios: list[str], objectives: list[str], n_seeds: int = 5) -> None:
    for sc in scenarios:
        res = weight_table(sc, range(1, n_seeds + 1), objectives)
        summary = {
            name: {k: v for k, v in o.items() if k != "rows"}
            for name, o in res["objectives"].items()
        }
        print(json.dumps({"scenario": sc, "summary": summary}), flush=True)
