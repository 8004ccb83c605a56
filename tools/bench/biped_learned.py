"""Benchmark of the learned warm start: each biped scenario solved cold (GA + IPOPT) and from
the learned gait (`gait.warm_start`, no GA), W and time of both.

    python -m tools.bench.biped_learned [--model svr] [--max-iter 60]   # one JSON line

Taken on a 2-core machine shared with other agents: the process's CPU seconds beside wall
seconds. The model is trained once before the timings (as a run does it once per process).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ("flat", "slope", "stairs", "turn")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--model", default="svr", choices=("svr", "mlp"))
    parser.add_argument("--max-iter", type=int, default=60)
    args = parser.parse_args()
    from sim.core.scenario import load_scenario
    from sim.kinds.biped import learned
    from tools.biped_optimise import optimise_step

    learned.shipped(args.model)
    rows = {}
    for name in SCENARIOS:
        path = ROOT / "scenarios" / f"biped_{name}.yaml"
        cold = optimise_step(load_scenario(path))
        warm = optimise_step(
            load_scenario(
                path, [f"gait.warm_start={args.model}", f"refine.max_iter={args.max_iter}"]
            )
        )
        rows[name] = {
            "W_cold": round(cold.work, 4),
            "W_warm": round(warm.work, 4),
            "W_learned_seed": round(warm.seed_work, 4),
            "seed_feasible": warm.seed_feasible,
            "feasible": [cold.feasible, warm.feasible],
            "W_diff_percent": round(100 * (warm.work - cold.work) / cold.work, 3),
            "cold_s": round(cold.timing["total_s"], 3),
            "cold_cpu_s": round(cold.timing["cpu_s"], 3),
            "warm_s": round(warm.timing["total_s"], 3),
            "warm_cpu_s": round(warm.timing["cpu_s"], 3),
            "warm_ipopt_iterations": warm.ipopt.get("iterations"),
        }
    print(
        json.dumps(
            {
                "bench": "biped_learned",
                "model": args.model,
                "max_iter": args.max_iter,
                "target_warm_s": 0.5,
                "target_W_within_percent": 1.0,
                "scenarios": rows,
                "load": "2 cores shared with other agents",
            }
        )
    )


if __name__ == "__main__":
    main()
