"""The lecture's table: one single-objective GA per objective, its value and weights, and
whether the lecture's trend holds (w1 the largest, then the gradient weight w4, the
repulsive w2 and tangential w3 smallest)."""

from __future__ import annotations

from typing import Any

from optim.ga import run_ga
from sim.kinds.rover.config import OBJECTIVE_NAMES
from sim.kinds.rover.problem import WEIGHT_NAMES, RoverProblem


def lecture_table(
    problem: RoverProblem, population: int, generations: int, seed: int
) -> list[dict[str, Any]]:
    """One row per objective: the best single-objective GA solution (value, w1..w4,
    feasibility, and its decoded path)."""
    rows = []
    for name in OBJECTIVE_NAMES:
        single = problem.single(name)
        res = run_ga(single, population=population, generations=generations, seed=seed)
        x = res.X[0]
        rows.append(
            {
                "objective": name,
                "value": float(res.F[0, 0]),
                "feasible": bool(res.feasible[0]),
                "weights": {n: float(v) for n, v in zip(WEIGHT_NAMES, x, strict=True)},
                "solution": single.decode(x),
            }
        )
    return rows


def trend(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per row and overall: is w1 the largest, w4 next, and w2, w3 below both? (The lecture:
    "w1 attractive is always the highest and then followed by the gradient force".)"""
    per = {}
    for row in rows:
        w = row["weights"]
        per[row["objective"]] = {
            "w1_largest": w["w1"] >= max(w["w2"], w["w3"], w["w4"]),
            "gradient_second": w["w4"] >= max(w["w2"], w["w3"]),
            "order": sorted(w, key=w.get, reverse=True),
        }
    holds = all(p["w1_largest"] and p["gradient_second"] for p in per.values())
    return {"holds": holds, "rows": per}
