"""Benchmark of issue 10: one biped step's whole optimisation (GA + IPOPT) and the Exudyn walk.

    python -m tools.bench.biped                    # prints one JSON line
    python -m tools.bench.biped --ga-seconds 180   # also the GA alone for 180 s (the lecture's)

Timings were taken on a 2-core machine shared with other work: wall times suffer from that
load, so the process's own CPU times are printed beside them.

Figures: wall time of `optimise_step` on scenarios/biped_flat.yaml (median of --repeats runs,
with its GA and IPOPT parts) and its W; with --ga-seconds the best W the GA alone (population
100) reaches in that time on the same machine, so the speed is not bought with quality; the
warm-started solve from the optimum's neighbourhood; the Exudyn walk's real-time factor
(simulated / wall time) and its checks (fell, CoP against the ZMP, momentum balance).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import time
from pathlib import Path

import numpy as np

from optim.ga import GenerationReport, run_ga
from sim.core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "biped_flat.yaml"


class _OutOfTime(Exception):
    pass


def ga_alone(config, seconds: float, population: int = 100) -> dict:
    """The GA by itself for `seconds` of wall time: best feasible W found."""
    from sim.kinds.biped.problem import BipedProblem

    problem = BipedProblem(config)
    best = {"work": float("inf"), "generations": 0, "evaluations": 0}
    start = time.perf_counter()

    def watch(rep: GenerationReport) -> None:
        best["generations"], best["evaluations"] = rep.generation, rep.n_evals
        feasible = rep.F[rep.feasible, 0]
        if len(feasible):
            best["work"] = min(best["work"], float(feasible.min()))
        if time.perf_counter() - start > seconds:
            raise _OutOfTime

    with contextlib.suppress(_OutOfTime):
        run_ga(
            problem, population=population, generations=5000, seed=config.seed, on_generation=watch
        )
    best["seconds"] = time.perf_counter() - start
    best["population"] = population
    return best


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--ga-seconds", type=float, default=0.0)
    parser.add_argument("--steps", type=int, default=4)
    args = parser.parse_args()
    from sim.kinds.biped.exudyn_model import walk
    from sim.kinds.biped.problem import BipedProblem
    from tools.biped_optimise import optimise_step

    config = load_scenario(SCENARIO)
    runs = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        problem = BipedProblem(config)
        sol = optimise_step(config, problem=problem)
        runs.append((time.perf_counter() - t0, sol))
    total = statistics.median_low([r[0] for r in runs])
    sol = next(r[1] for r in runs if r[0] == total)
    rng = np.random.default_rng(0)
    span = problem.xu - problem.xl
    near = np.clip(sol.P + 0.02 * span * rng.standard_normal(len(span)), problem.xl, problem.xu)
    t0, c0 = time.perf_counter(), time.process_time()
    warm = optimise_step(config, warm_start=near, problem=problem)
    warm_s, warm_cpu = time.perf_counter() - t0, time.process_time() - c0
    # issue 25's figure: a step from the learned gait (gait.warm_start) and IPOPT, its problem
    # built before (as for every step after the first of a run), median of --repeats
    learned_cfg = load_scenario(SCENARIO, ["gait.warm_start=mlp"])
    learned_problem = BipedProblem(learned_cfg)
    _ = learned_problem.smooth
    learned = []
    for _ in range(args.repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        lw = optimise_step(learned_cfg, problem=learned_problem)
        learned.append((time.process_time() - c0, time.perf_counter() - t0, lw))
    walk_cfg = load_scenario(SCENARIO, [f"verify.steps={args.steps}"])
    result = walk(walk_cfg, sol.P)
    walked = result.summary
    out = {
        "bench": "biped",
        "scenario": SCENARIO.name,
        "optimise_s_median": round(total, 3),
        "optimise_s_all": [round(r[0], 3) for r in runs],
        "optimise_cpu_s_all": [round(r[1].timing["cpu_s"], 3) for r in runs],
        "ga_s": round(sol.timing["ga_s"], 3),
        "refine_s": round(sol.timing["refine_s"], 3),
        "ga_budget": [config.ga.population, config.ga.generations],
        "ipopt": sol.ipopt,
        "W_ga_seed": round(sol.seed_work, 4),
        "W": round(sol.work, 4),
        "W_all": [round(r[1].work, 4) for r in runs],
        "feasible": sol.feasible,
        "zmp_margin_mm": round(1e3 * sol.decoded["zmp_margin"], 2),
        "warm_start_s": round(warm_s, 3),
        "warm_start_cpu_s": round(warm_cpu, 3),
        "W_warm": round(warm.work, 4),
        "learned_warm_start": {
            "cpu_s_median": round(statistics.median(x[0] for x in learned), 3),
            "wall_s_median": round(statistics.median(x[1] for x in learned), 3),
            "W": round(learned[0][2].work, 4),
            "ipopt_iterations": learned[0][2].ipopt.get("iterations"),
            "target_cpu_s": 0.5,
        },
        "target_s": 2.0,
        "walk": {
            "steps": args.steps,
            "real_time_factor": round(walked["sim_time"] / result.wall_s, 3),
            "wall_s": round(result.wall_s, 3),
            "cpu_s": round(result.cpu_s, 3),
            "real_time_factor_cpu": round(walked["sim_time"] / result.cpu_s, 3),
            "fell": walked["fell"],
            "distance_m": round(walked["distance"], 3),
            "planned_distance_m": round(walked["planned_distance"], 3),
            "cop_vs_zmp_in_foot_mean_m": round(walked["cop_vs_zmp_in_foot_mean"], 4),
            "vertical_impulse_error": round(walked["vertical_impulse_error"], 4),
            "torque_rms_error_Nm": round(walked["torque_rms_error"], 3),
            "torque_rms_plan_Nm": round(walked["torque_rms_plan"], 3),
            "work_per_step_J": round(walked["work_per_step"], 3),
            "planned_work_per_step_J": round(walked["planned_work_per_step"], 3),
            "max_penetration_mm": round(1e3 * walked["max_penetration"], 2),
            "target_rtf": 0.5,
        },
    }
    if args.ga_seconds > 0:
        ga = ga_alone(config, args.ga_seconds)
        out["ga_alone"] = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in ga.items()}
        out["W_no_worse_than_ga_alone"] = bool(sol.work <= ga["work"] + 1e-9)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
