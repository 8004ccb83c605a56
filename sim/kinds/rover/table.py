"""The lecture's table: whether its trend holds over the single-objective runs (the runner's
`ga.single_objective`): w1 the largest, then the gradient weight w4, the repulsive w2 and
tangential w3 smallest."""

from __future__ import annotations

from typing import Any


def trend(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per single-objective solution (its `optimised` objective and `weights`) and overall: is
    w1 the largest, w4 next, and w2, w3 below both? (The lecture:
    "w1 attractive is always the highest and then followed by the gradient force".)"""
    per = {}
    for row in rows:
        w = row["weights"]
        per[row["optimised"]] = {
            "w1_largest": w["w1"] >= max(w["w2"], w["w3"], w["w4"]),
            "gradient_second": w["w4"] >= max(w["w2"], w["w3"]),
            "order": sorted(w, key=w.get, reverse=True),
        }
    holds = all(p["w1_largest"] and p["gradient_second"] for p in per.values())
    return {"holds": holds, "rows": per}
