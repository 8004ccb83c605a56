"""Benchmark of issue 12: exact enumeration time, GA-vs-exact hypervolume, whole run vs GA.

    python -m tools.bench.grasp_exact            # prints one JSON line
    python -m tools.bench.grasp_exact --seeds 10 # the HV ratios at seeds 1..10 (6 minutes)

Figures: seconds to enumerate every subset of n = 64 candidates for four frictionless fingers
(C(64, 4) = 635,376) and three with friction (C(64, 3) = 41,664); the GA front's hypervolume
as a share of the exact front's (optim.quality) on every grasp scenario and on seeded random
polygons, with the lecture's relaxed constraints and with cosim's defaults, at each scenario's
budget and seed; and the wall time of `cosim run scenarios/grasp_form_rectangle.yaml` (fresh
process) against `optim.ga.run_ga` alone on the same problem and budget, in one process run.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

from optim.exact import solve_exact
from optim.ga import run_ga
from optim.quality import front_quality
from sim.core import polygon as geometry
from sim.core.scenario import load_scenario
from sim.kinds.grasp.config import GraspConfig
from sim.kinds.grasp.problem import GraspProblem

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ["grasp_form_rectangle", "grasp_form_star", "grasp_force_triangle"]
RANDOM_POLYGONS = 4  # two convex, two not, per closure type


def relaxed(config: GraspConfig) -> list[str]:
    """The lecture's constraints: no closure margin, point fingers, spacing just under the
    sample spacing (neighbouring candidates allowed, not the same one twice)."""
    sample = geometry.perimeter(config.vertices) / config.boundary_points
    return ["min_closure_margin=0", "finger_radius=0.0001", f"min_spacing={0.99 * sample:.6g}"]


def random_polygon(rng: np.random.Generator, convex: bool, size: float = 0.1) -> np.ndarray:
    """A counter-clockwise polygon about the origin: the hull of random points (convex) or a
    star-shaped outline with random radii (not convex), 5 to 9 vertices, about `size` across."""
    n = int(rng.integers(5, 10))
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    ang += np.linspace(0, 2 * np.pi, n, endpoint=False) - ang  # spread, then jitter
    ang += rng.uniform(-0.3, 0.3, n) * np.pi / n
    if convex:
        r = rng.uniform(0.7, 1.0, n) * size / 2
        pts = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
        hull = shapely.MultiPoint(pts).convex_hull
        pts = np.asarray(hull.exterior.coords)[:-1]
        if geometry.signed_area(pts) < 0:
            pts = pts[::-1]
        return pts
    r = np.where(np.arange(n) % 2 == 0, 1.0, rng.uniform(0.35, 0.7, n)) * size / 2
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


def polygon_config(name: str, vertices: np.ndarray, closure: str, seed: int) -> GraspConfig:
    data = {
        "name": name,
        "kind": "grasp",
        "seed": seed,
        "object": {"shape": "polygon", "vertices": [[float(x), float(y)] for x, y in vertices]},
        "closure": closure,
        "boundary_points": 64,
    }
    if closure == "force":
        data["mu"] = 0.4
    return GraspConfig.model_validate(data)


def cases(polygon_seed: int = 12) -> list[tuple[str, GraspConfig]]:
    """Every grasp scenario and the seeded random polygons, default constraints."""
    out = [(name, load_scenario(ROOT / "scenarios" / f"{name}.yaml")) for name in SCENARIOS]
    rng = np.random.default_rng(polygon_seed)
    for closure in ("form", "force"):
        for i in range(RANDOM_POLYGONS):
            convex = i % 2 == 0
            name = f"random_{'convex' if convex else 'concave'}_{closure}_{i}"
            out.append((name, polygon_config(name, random_polygon(rng, convex), closure, 1 + i)))
    return out


def variants() -> list[tuple[str, GraspConfig]]:
    """Each case twice, "<name>/relaxed" (the lecture's constraints) and "<name>/default"."""
    out = []
    for name, cfg in cases():
        out += [(f"{name}/relaxed", with_overrides(cfg, relaxed(cfg))), (f"{name}/default", cfg)]
    return out


def with_overrides(config: GraspConfig, overrides: list[str]) -> GraspConfig:
    data = config.model_dump(mode="json", exclude_none=True)
    for item in overrides:
        key, _, value = item.partition("=")
        data[key] = float(value)
    return GraspConfig.model_validate(data)


def _cpu_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def exact_times(repeat: int = 3) -> dict[str, float]:
    """Median wall and CPU seconds to enumerate every subset for n = 64: four frictionless
    fingers on the rectangle, three with friction on the pentagon (default constraints). CPU
    time is the figure to trust on a shared machine."""
    rect = load_scenario(ROOT / "scenarios" / "grasp_form_rectangle.yaml", ["boundary_points=64"])
    pent = load_scenario(ROOT / "scenarios" / "grasp_force_triangle.yaml", ["boundary_points=64"])
    out = {}
    for key, cfg in (("n64_k4_form", rect), ("n64_k3_force", pent)):
        problem = GraspProblem(cfg)
        wall, cpu = [], []
        for _ in range(repeat):
            t, c = time.perf_counter(), time.process_time()
            solve_exact(problem)
            wall.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        out[f"exact_s_{key}"] = round(statistics.median(wall), 3)
        out[f"exact_cpu_s_{key}"] = round(statistics.median(cpu), 3)
    return out


# the same GA as a process of its own: interpreter, imports, scenario, problem and GA
BARE_GA = """
import sys
from optim.ga import run_ga
from sim.core.scenario import load_scenario
from sim.kinds.grasp.problem import GraspProblem
cfg = load_scenario(sys.argv[1])
run_ga(GraspProblem(cfg), population=cfg.ga.population, generations=cfg.ga.generations,
       seed=cfg.seed)
"""


def whole_run_vs_ga(repeat: int = 3) -> dict[str, float]:
    """`cosim run` of the rectangle in a fresh process against `run_ga` alone on the same
    problem and budget, in a fresh process (`ratio_process`) and in this one (`ratio`),
    alternating, medians of wall and CPU seconds."""
    path = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
    cfg = load_scenario(path)
    problem = GraspProblem(cfg)
    runs, gas, run_cpu, ga_cpu = [], [], [], []
    ga_procs, ga_proc_cpu = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "tools.cli", "run", str(path), "--out", f"{tmp}/r"]
            t, c = time.perf_counter(), _cpu_children()
            subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
            runs.append(time.perf_counter() - t)
            run_cpu.append(_cpu_children() - c)
        t, c = time.perf_counter(), _cpu_children()
        subprocess.run([sys.executable, "-c", BARE_GA, str(path)], check=True, cwd=ROOT)
        ga_procs.append(time.perf_counter() - t)
        ga_proc_cpu.append(_cpu_children() - c)
        t, c = time.perf_counter(), time.process_time()
        run_ga(problem, population=cfg.ga.population, generations=cfg.ga.generations, seed=cfg.seed)
        gas.append(time.perf_counter() - t)
        ga_cpu.append(time.process_time() - c)
    med = statistics.median
    return {
        "cosim_run_s": round(med(runs), 2),
        "bare_ga_s": round(med(gas), 2),
        "ratio": round(med(runs) / med(gas), 2),
        "bare_ga_process_s": round(med(ga_procs), 2),
        "ratio_process": round(med(runs) / med(ga_procs), 2),
        "ratio_process_cpu": round(med(run_cpu) / med(ga_proc_cpu), 2),
        "cosim_run_cpu_s": round(med(run_cpu), 2),
        "bare_ga_cpu_s": round(med(ga_cpu), 2),
        "ratio_cpu": round(med(run_cpu) / med(ga_cpu), 2),
    }


def quality(config: GraspConfig, seed: int | None = None) -> dict[str, float]:
    """GA (the config's budget and seed) against exact, with timings."""
    problem = GraspProblem(config)
    t = time.perf_counter()
    exact = solve_exact(problem)
    t_exact = time.perf_counter() - t
    t = time.perf_counter()
    ga = run_ga(
        problem,
        population=config.ga.population,
        generations=config.ga.generations,
        seed=config.seed if seed is None else seed,
    )
    t_ga = time.perf_counter() - t
    q = front_quality(ga.F[ga.feasible], exact.F[exact.feasible], problem.objectives)
    return {"ratio": round(q.ratio, 5), "exact_s": round(t_exact, 3), "ga_s": round(t_ga, 3)}


def over_seeds(seeds: int) -> dict[str, object]:
    """Every case and mode at seeds 1..`seeds` instead of the scenario's: how often the GA
    front falls under 0.99 of the exact hypervolume, the worst and the mean."""
    ratios: dict[str, list[float]] = {}
    for key, c in variants():
        problem = GraspProblem(c)
        exact = solve_exact(problem)
        front = exact.F[exact.feasible]
        row = []
        budget = {"population": c.ga.population, "generations": c.ga.generations}
        for seed in range(1, seeds + 1):
            ga = run_ga(problem, seed=seed, **budget)
            q = front_quality(ga.F[ga.feasible], front, problem.objectives)
            row.append(round(q.ratio, 5))
        ratios[key] = row
    every = [r for row in ratios.values() for r in row]
    return {
        "bench": "grasp_exact_seeds",
        "runs": len(every),
        "below_0.99": sum(r < 0.99 for r in every),
        "hv_ratio_min": min(every),
        "hv_ratio_mean": round(statistics.mean(every), 5),
        "hv_ratio_min_per_case": {k: min(v) for k, v in ratios.items()},
    }


def main() -> None:
    if "--seeds" in sys.argv:
        print(json.dumps(over_seeds(int(sys.argv[sys.argv.index("--seeds") + 1]))))
        return
    figures: dict[str, object] = {"bench": "grasp_exact", "load_avg_1min": os.getloadavg()[0]}
    figures |= exact_times()
    ratios = {key: quality(c) for key, c in variants()}
    figures["hv_ratio"] = {k: v["ratio"] for k, v in ratios.items()}
    figures["hv_ratio_min"] = min(v["ratio"] for v in ratios.values())
    figures["target_hv_ratio"] = 0.99
    figures["whole_run_vs_ga"] = whole_run_vs_ga()
    figures["target_whole_run_vs_ga"] = 2.0
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
