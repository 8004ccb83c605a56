"""Benchmark of issue 9 (the rover): GA weight tuning, Exudyn speed, the whole default run,
the lecture's table.

    python -m tools.bench.rover                 # prints one JSON line
    python -m tools.bench.rover --png runs/x    # also writes terrain.png there
    python -m tools.bench.rover --scenario scenarios/rover_craters.yaml

Figures:

Wall times depend on what else runs on the machine; CPU times (`*cpu*`, this process) less
so, and are given beside them.

- `ga_512`: NSGA-II over f1..f4, population 40 x 30 generations on a 512 x 512 heightmap
  (40 m square, hills, roughness, 20 rocks): wall time, candidate evaluations per second;
  and the same rollouts one candidate at a time (`per_candidate_evals_per_s`, numpy but no
  population axis), to show what the population axis buys.
- `exudyn`: the rover driving 20 s of its path on the 512 x 512 terrain meshed at 0.25 m
  (>= 20k triangles): real-time factor, with the physics checks of the summary.
- `default_run`: scenarios/rover_hills.yaml (or --scenario) as a run does it: the lecture's
  table (four single-objective GAs), NSGA-II, IPOPT refinement of one front solution, one
  Exudyn drive of the refined path; wall time of each part and in all; the refinement's
  change of f1..f4 and the drive's agreement with the quasi-static model.
- `lecture_table`: per objective its value and w1..w4, and whether the lecture's trend holds
  (w1 largest, then w4 the gradient weight, w2 and w3 smallest).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from optim.ga import run_ga
from optim.refine import refine
from optim.select import spread
from sim.kinds.rover.config import OBJECTIVE_NAMES, RoverConfig
from sim.kinds.rover.drive import simulate
from sim.kinds.rover.figures import terrain_png
from sim.kinds.rover.problem import RoverProblem
from sim.kinds.rover.table import lecture_table, trend
from sim.scenario import load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[2]
BIG = """\
name: bench512
kind: rover
seed: 11
terrain:
  size: [40.0, 40.0]
  resolution: 0.0782778864970646   # 40 m / 511: a 512 x 512 heightmap
  hills: {count: 9, size: [0.5, 2.0], radius: [3.0, 7.0]}
  roughness: {amplitude: 0.03, wavelength: 0.8}
rocks:
  random: {count: 20, radius: [0.3, 0.7]}
start: [3.0, 3.0]
goal: [36.0, 35.0]
sim: {mesh: 0.25}
"""


def _ga_512() -> dict[str, Any]:
    cfg = parse_scenario(BIG, "bench512")
    assert isinstance(cfg, RoverConfig)
    t = time.perf_counter()
    problem = RoverProblem(cfg)
    setup = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time()
    res = run_ga(problem, population=40, generations=30, seed=1)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    n_evals = 40 * 31  # initial population and 30 offspring generations
    X = np.random.default_rng(0).uniform(problem.xl, problem.xu, (40, 4))
    t = time.perf_counter()
    for x in X:
        problem.evaluate(x[None])
    one = (time.perf_counter() - t) / len(X)
    return {
        "grid": list(problem.terrain.shape),
        "setup_s": setup,
        "wall_s": wall,
        "cpu_s": cpu,
        "evals_per_s": n_evals / wall,
        "per_candidate_evals_per_s": 1.0 / one,
        "per_candidate_estimate_s": one * n_evals,
        "front": len(res.F),
        "feasible": int(res.feasible.sum()),
        "problem": problem,
        "x": res.X[0],
    }


def _exudyn(problem: RoverProblem, x: np.ndarray) -> dict[str, Any]:
    path = np.asarray(problem.decode(x)["path"])
    c = time.process_time()
    res = simulate(problem.config, problem.terrain, path, duration=20.0)
    s = res.summary
    cpu = time.process_time() - c
    return {
        "cpu_s": cpu,
        "real_time_factor_cpu": s["speed"]["sim_s"] / cpu,
        "triangles": s["speed"]["triangles"],
        "sim_s": s["speed"]["sim_s"],
        "wall_s": s["speed"]["wall_s"],
        "real_time_factor": s["speed"]["real_time_factor"],
        "step": s["speed"]["step"],
        "physics": s["physics"],
    }


def _default_run(scenario: Path, png: Path | None) -> dict[str, Any]:
    cfg = load_scenario(scenario)
    assert isinstance(cfg, RoverConfig)
    parts: dict[str, float] = {}
    cpu: dict[str, float] = {}
    clock = [time.perf_counter(), time.process_time()]

    def lap(name: str) -> None:
        now = [time.perf_counter(), time.process_time()]
        parts[name + "_s"] = now[0] - clock[0]
        cpu[name + "_s"] = now[1] - clock[1]
        clock[:] = now

    t0, c0 = time.perf_counter(), time.process_time()
    problem = RoverProblem(cfg)
    lap("terrain")
    rows = lecture_table(problem, cfg.ga.population, cfg.ga.generations, cfg.seed)
    lap("table")
    ga = run_ga(
        problem, population=cfg.ga.population, generations=cfg.ga.generations, seed=cfg.seed
    )
    lap("nsga2")
    feasible = np.nonzero(ga.feasible)[0]
    pool = feasible if len(feasible) else np.arange(len(ga.F))
    pick = pool[spread(ga.F[pool], problem.objectives, max(cfg.refine.solutions, 1))[0]]
    nlp = problem.refinement(ga.X[pick])
    r = refine(nlp, problem.objectives, max_iter=cfg.refine.max_iter)
    lap("refine")
    drive = simulate(cfg, problem.terrain, np.asarray(r.decoded["path"]))
    lap("exudyn")
    total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    seed_f = dict(zip(OBJECTIVE_NAMES, ga.F[pick].tolist(), strict=True))
    ref_f = dict(zip(OBJECTIVE_NAMES, r.F.tolist(), strict=True))
    s = drive.summary
    if png is not None:
        png.mkdir(parents=True, exist_ok=True)
        paths = {f"{row['objective']} alone": np.asarray(row["solution"]["path"]) for row in rows}
        paths["NSGA-II pick"] = np.asarray(problem.decode(ga.X[pick])["path"])
        paths["refined (IPOPT)"] = np.asarray(r.decoded["path"])
        paths["driven (Exudyn)"] = np.array([rec["position"] for rec in drive.records])
        terrain_png(
            png / "terrain.png",
            problem.terrain.heights,
            problem.terrain.resolution,
            problem.terrain.rocks,
            paths,
            cfg.start,
            cfg.goal,
            title=f"{cfg.name}: single-objective GA paths, NSGA-II, refined, driven",
        )
    return {
        "total_s": total,
        "total_cpu_s": total_cpu,
        "parts": parts,
        "parts_cpu": cpu,
        "refine": {
            "status": r.status,
            "iterations": r.iterations,
            "step": r.step,
            "seed": seed_f,
            "refined": ref_f,
            "change": {k: (ref_f[k] - seed_f[k]) / abs(seed_f[k]) for k in OBJECTIVE_NAMES},
        },
        "drive": {
            "reached": s["reached"],
            "time": s["time"],
            "real_time_factor": s["speed"]["real_time_factor"],
            "triangles": s["speed"]["triangles"],
            "relative_difference_to_quasi_static": s["relative_difference"],
            "physics": s["physics"],
        },
        "table": rows,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--png", type=Path, default=None, help="folder for terrain.png")
    ap.add_argument(
        "--scenario", type=Path, default=ROOT / "scenarios" / "rover_hills.yaml", help="default run"
    )
    args = ap.parse_args()
    ga = _ga_512()
    problem, x = ga.pop("problem"), ga.pop("x")
    exu = _exudyn(problem, x)
    run = _default_run(args.scenario, args.png)
    rows = run.pop("table")
    table = [
        {"objective": r["objective"], "value": r["value"], "feasible": r["feasible"]} | r["weights"]
        for r in rows
    ]
    out = {
        "ga_512": ga,
        "exudyn": exu,
        "default_run": run,
        "lecture_table": {"rows": table, "trend": trend(rows)},
    }
    print(json.dumps(out, default=float))


if __name__ == "__main__":
    main()
