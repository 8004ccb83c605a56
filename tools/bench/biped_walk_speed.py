"""Benchmark of issue 25's walk target: the biped walk in Exudyn at >= 1x real time.

    python -m tools.bench.biped_walk_speed                      # biped_flat, 4 steps
    python -m tools.bench.biped_walk_speed scenarios/biped_stairs.yaml --repeats 2
    python -m tools.bench.biped_walk_speed --baseline ../main   # against another checkout

One gait per scenario (GA + IPOPT, `optimise_step`), then `walk()` with and without
`verify.contact_parking` back to back, `--repeats` times each, alternating (the machine is
shared: compare the two within one run). Printed per setting: the walk's CPU and wall time
(whole `walk()`, records and the energy measure included), the solver's part, the real-time
factors (simulated / CPU and / wall time), microseconds per integration step; and that both
walk the same (work per step, walked/planned, energy account, chatter, parked share, steps in
which a parked foot touched: must be 0). The ratio lines give old / new CPU time; with
--baseline the same walk with another checkout's code (its own process, alternating).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from sim.core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def _one(config, P) -> dict:
    from sim.kinds.biped.exudyn_model import walk

    wall, cpu = time.perf_counter(), time.process_time()
    res = walk(config, P)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    s = res.summary
    return {
        "cpu_s": cpu,
        "wall_s": wall,
        "solve_cpu_s": res.cpu_s,
        "sim_s": s["sim_time"],
        "steps": s.get("integration_steps", 0),
        "work_J_per_step": s.get("work_per_step"),
        "work_ratio": s.get("work_per_step", 0.0) / s["planned_work_per_step"],
        "energy_open": s.get("energy", {}).get("residual_share"),
        "chatter": s.get("chatter_share"),
        "parked_share": s.get("parked_share"),
        "parked_touching": s.get("parked_touching"),
        "fell": s["fell"],
    }


_BASELINE = """
import json, sys, time
import numpy as np
from sim.core.scenario import load_scenario
from sim.kinds.biped.exudyn_model import walk
path, sets, P = json.loads(sys.argv[1])
config = load_scenario(path, sets)
wall, cpu = time.perf_counter(), time.process_time()
s = walk(config, np.asarray(P, float)).summary
print(json.dumps({"cpu_s": time.process_time() - cpu, "wall_s": time.perf_counter() - wall,
    "sim_s": s["sim_time"], "work_J_per_step": s.get("work_per_step"),
    "work_ratio": s.get("work_per_step", 0.0) / s["planned_work_per_step"], "fell": s["fell"]}))
"""


def _baseline(checkout: Path, path: Path, sets: list[str], P) -> dict:
    """The same walk with another checkout's code (e.g. the main branch), in a process of its
    own (its `sim` package first on the path)."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    arg = json.dumps([str(path), sets, [float(p) for p in P]])
    out = subprocess.run(
        [sys.executable, "-c", _BASELINE, arg],
        cwd=checkout,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def measure(path: Path, sets: list[str], repeats: int, baseline: Path | None = None) -> dict:
    from tools.biped_optimise import optimise_step

    config = load_scenario(path, sets)
    P = optimise_step(config).P
    off = config.model_copy(
        update={"verify": config.verify.model_copy(update={"contact_parking": False})}
    )
    runs: dict[str, list[dict]] = {"parking": [], "no_parking": []}
    base: list[dict] = []
    for _ in range(repeats):
        if baseline is not None:
            base.append(_baseline(baseline, path, sets, P))
        runs["no_parking"].append(_one(off, P))
        runs["parking"].append(_one(config, P))
    out: dict = {"bench": "biped_walk_speed", "scenario": path.name, "set": sets}
    for name, rs in runs.items():
        cpu = statistics.median(r["cpu_s"] for r in rs)
        wall = statistics.median(r["wall_s"] for r in rs)
        r0 = rs[0]
        out[name] = {
            "cpu_s": round(cpu, 3),
            "wall_s": round(wall, 3),
            "solve_cpu_s": round(statistics.median(r["solve_cpu_s"] for r in rs), 3),
            "rtf_cpu": round(r0["sim_s"] / cpu, 3),
            "rtf_wall": round(r0["sim_s"] / wall, 3),
            "us_per_step_cpu": round(1e6 * cpu / max(r0["steps"], 1), 1),
            **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in r0.items()},
        }
    out["cpu_ratio_no_parking_over_parking"] = round(
        out["no_parking"]["cpu_s"] / out["parking"]["cpu_s"], 3
    )
    if base:
        cpu = statistics.median(b["cpu_s"] for b in base)
        out["baseline"] = {
            "checkout": baseline.name,
            "cpu_s": round(cpu, 3),
            "rtf_cpu": round(base[0]["sim_s"] / cpu, 3),
            "work_J_per_step": base[0]["work_J_per_step"],
            "work_ratio": round(base[0]["work_ratio"], 4),
            "fell": base[0]["fell"],
        }
        out["cpu_ratio_baseline_over_parking"] = round(cpu / out["parking"]["cpu_s"], 3)
    out["target_rtf"] = 1.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenarios", nargs="*", type=Path)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument(
        "--baseline", type=Path, help="another checkout (e.g. main) walked the same, alternating"
    )
    args = parser.parse_args()
    for path in args.scenarios or [ROOT / "scenarios" / "biped_flat.yaml"]:
        path = path.resolve()
        print(json.dumps(measure(path, args.sets, args.repeats, args.baseline)), flush=True)


if __name__ == "__main__":
    main()
