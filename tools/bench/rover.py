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
- `default_run`: scenarios/rover_hills.yaml (or --scenario) through the real runner (no
  recordings): the lecture's table (a GA per objective), NSGA-II, IPOPT refinement, the
  Exudyn drive, the pictures (in `--png DIR/run`); wall time of each stage and in all; the
  refinement's change of f1..f4 and the drive's agreement with the quasi-static model.
- `lecture_table`: per objective its value and w1..w4, and whether the lecture's trend holds
  (w1 largest, then w4 the gradient weight, w2 and w3 smallest).

    python -m tools.bench.rover --agreement     # issue 21: the model against Exudyn
    python -m tools.bench.rover --agreement --modes all --cases "rover_hills s3"

`agreement` (alone, one JSON line per terrain, then a summary line): whole runs (MCAP on) of
rover_hills, rover_craters, both at other seeds, and two terrains of other shapes (a ramp
among hills and craters; craters only, denser), each: Exudyn's f1..f4 against the
quasi-static model's on the driven track (`verification.relative_difference`, targets
|f1| <= 10 %, |f2|, |f3| <= 5 %), f3's parts {terrain, turning} of both, the planned
(GA + refinement) f1..f4 against the driven ones, and the driven path length in result.json
against the one recomputed from the poses read back from recording.mcap (target 5 %), and
the turning share of Exudyn's f3 (target <= 10 % with corner steering). `--modes` runs each
terrain per rover mode (`rigid skid`, the default; `rigid corner`, `rocker_bogie skid`,
`rocker_bogie corner`; `all`), `--cases` a subset of the terrains, `--set KEY=VALUE` any
further override (also for the default run); the summary line has the worst gaps per mode.

    python -m tools.bench.rover --ga-seeds      # issue 21: the GA's spread over its seeds
    python -m tools.bench.rover --weights       # issue 21: the weight table over GA seeds

`ga_seeds`: on rover_hills' terrain, the single-objective GA's best feasible f2 for GA seeds
1..5 at three budgets (population x generations 40 x 30, the scenario's, 40 x 60, 80 x 60)
and 40 x 30 followed by a bounded Nelder-Mead polish of the best weights (f2 plus a
penalty on the constraints, at most 80 evaluations): per budget the values, their spread
(max - min) / min (target 2 %) and the CPU time.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from optim.ga import run_ga
from sim.core.scenario import parse_scenario
from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.drive import simulate
from sim.kinds.rover.problem import RoverProblem
from sim.kinds.rover.table import trend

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
        "real_time_factor_cpu": s["model"]["sim_s"] / cpu,
        "triangles": s["model"]["triangles"],
        "sim_s": s["model"]["sim_s"],
        "wall_s": res.wall_s,
        "real_time_factor": s["model"]["sim_s"] / res.wall_s,
        "step": s["model"]["step"],
        "physics": s["physics"],
    }


def _default_run(scenario: Path, png: Path | None, sets: list[str] | None = None) -> dict[str, Any]:
    """The whole default run as `cosim run` does it (no recordings): the lecture's table
    (one GA per objective), NSGA-II, IPOPT refinement, the Exudyn drive, the pictures."""
    import tempfile

    from tools.runner import RunOptions, run_scenario

    with tempfile.TemporaryDirectory() as tmp:
        out = (png / "run") if png is not None else Path(tmp) / "run"
        t0, c0 = time.perf_counter(), time.process_time()
        run = run_scenario(
            scenario, RunOptions(out=out, mcap=False, rerun=False, overrides=list(sets or []))
        )
        total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
    result = run.result
    sols = result["solutions"]
    refined = next(s for s in sols if s["stage"] == "refined")
    seed_f = sols[refined["seed_solution"]]["objectives"]
    ref_f = refined["objectives"]
    drive = next(s["verification"] for s in sols if s.get("verification"))
    return {
        "total_s": total,
        "total_cpu_s": total_cpu,
        "parts": {k: v for k, v in result["timing"].items() if k.endswith("_s")},
        "refine": {
            "status": refined["solver"]["status"],
            "iterations": refined["solver"]["iterations"],
            "step": refined["solver"]["step"],
            "seed": seed_f,
            "refined": ref_f,
            "change": {k: (ref_f[k] - seed_f[k]) / abs(seed_f[k]) for k in ref_f},
        },
        "drive": {
            "reached": drive["reached"],
            "time": drive["time"],
            "real_time_factor_whole_stage": drive["model"]["sim_s"] / result["timing"]["verify_s"],
            "triangles": drive["model"]["triangles"],
            "relative_difference_to_quasi_static": drive["relative_difference"],
            "physics": drive["physics"],
        },
        "table": [s for s in sols if s["stage"] == "single"],
    }


MIXED = """\
name: bench_mixed
kind: rover
seed: 5
terrain:
  size: [30.0, 30.0]
  resolution: 0.25
  hills: {count: 4, size: [0.4, 1.5], radius: [3.0, 6.0]}
  craters: {count: 4, size: [0.3, 0.6], radius: [2.0, 4.0]}
  ramps:
    - {start: [8.0, 20.0], end: [16.0, 12.0], width: 8.0, height: 1.2}
  roughness: {amplitude: 0.025, wavelength: 0.7}
rocks:
  random: {count: 12, radius: [0.3, 0.6]}
start: [3.0, 26.0]
goal: [27.0, 4.0]
"""
PITTED = """\
name: bench_pitted
kind: rover
seed: 9
terrain:
  size: [28.0, 28.0]
  resolution: 0.2
  craters: {count: 14, size: [0.2, 0.5], radius: [1.5, 3.5]}
  roughness: {amplitude: 0.03, wavelength: 0.5}
rocks:
  random: {count: 16, radius: [0.3, 0.6]}
start: [3.0, 3.0]
goal: [25.0, 24.0]
"""
CASES: list[tuple[str, str | Path, int | None]] = [
    ("rover_hills s3", ROOT / "scenarios" / "rover_hills.yaml", 3),
    ("rover_craters s7", ROOT / "scenarios" / "rover_craters.yaml", 7),
    ("rover_hills s11", ROOT / "scenarios" / "rover_hills.yaml", 11),
    ("rover_craters s1", ROOT / "scenarios" / "rover_craters.yaml", 1),
    ("mixed s5", MIXED, None),
    ("pitted s9", PITTED, None),
]


def _recorded_length(mcap: Path) -> float:
    """3D length of the chassis track in the recording's /rover/state frames."""
    from bridge.mcap_read import read_frames

    pos = [f.data["position"] for f in read_frames(mcap) if f.topic == "/rover/state"]
    return float(np.sum(np.linalg.norm(np.diff(np.asarray(pos, float), axis=0), axis=1)))


#: the rover's suspension and steering modes `--modes` compares (scenario overrides)
MODES: dict[str, list[str]] = {
    "rigid skid": [],
    "rigid corner": ["rover.steering=corner"],
    "rocker_bogie skid": ["rover.suspension=rocker_bogie"],
    "rocker_bogie corner": ["rover.suspension=rocker_bogie", "rover.steering=corner"],
}


def _agreement(sets: list[str], modes: list[str], cases: list[str] | None) -> None:
    worst: dict[str, dict[str, float]] = {}
    for mode in modes:
        worst[mode] = {}
        for name, src, seed in CASES:
            if cases is not None and name not in cases:
                continue
            row = _agreement_row(name, src, seed, [*MODES[mode], *sets])
            row["mode"] = mode
            for k, x in row["relative_difference"].items():
                worst[mode][k] = max(worst[mode].get(k, 0.0), abs(x))
            print(json.dumps(row, default=float), flush=True)
    print(json.dumps({"worst_relative_difference": worst}))


def _agreement_row(
    name: str, src: str | Path, seed: int | None, overrides: list[str]
) -> dict[str, Any]:
    import tempfile

    from tools.runner import RunOptions, run_scenario, run_text

    with tempfile.TemporaryDirectory() as tmp:
        opts = RunOptions(
            seed=seed, out=Path(tmp) / "run", rerun=False, plots=False, overrides=overrides
        )
        t0 = time.perf_counter()
        is_file = isinstance(src, Path)
        run = run_scenario(src, opts) if is_file else run_text(str(src), opts, name)
        wall = time.perf_counter() - t0
        sol = next(s for s in run.result["solutions"] if s.get("verification"))
        recorded = _recorded_length(run.run_dir / "recording.mcap")
    v = sol["verification"]
    gap = v["relative_difference"]
    parts = v.get("f3_parts") or {"terrain": 0.0, "turning": 0.0}
    planned = sol.get("all_objectives") or sol["objectives"]
    row = {
        "terrain": name,
        "reached": v["reached"],
        "exudyn": v["objectives"],
        "model_on_track": v["quasi_static_on_track"],
        "relative_difference": gap,
        "f3_parts": {"exudyn": v.get("f3_parts"), "model": v.get("quasi_static_f3_parts")},
        "turning_share_of_f3": parts["turning"] / max(parts["turning"] + parts["terrain"], 1e-9),
        "planned": planned,
        "planned_vs_driven": {
            k: (v["objectives"][k] - planned[k]) / max(abs(planned[k]), 1e-9) for k in planned
        },
        "path_length": {
            "result_json": v.get("path_length", v["objectives"]["f4"]),
            "recorded_poses": recorded,
            "relative": (v.get("path_length", v["objectives"]["f4"]) - recorded)
            / max(recorded, 1e-9),
        },
        "run_s": wall,
        "overrides": overrides,
    }
    return row


def _polish(problem: RoverProblem, x0: np.ndarray, budget: int = 80) -> tuple[np.ndarray, float]:
    """Nelder-Mead from x0 within the bounds on f2 + 1e3 x the constraints' violation."""
    from scipy.optimize import minimize

    def cost(x: np.ndarray) -> float:
        ev = problem.evaluate(np.clip(x, problem.xl, problem.xu)[None])
        return float(ev.F[0, 0] + 1e3 * np.maximum(ev.G[0], 0.0).sum())

    res = minimize(
        cost,
        x0,
        method="Nelder-Mead",
        bounds=list(zip(problem.xl, problem.xu, strict=True)),
        options={"maxfev": budget, "xatol": 1e-3, "fatol": 1e-4},
    )
    return np.clip(res.x, problem.xl, problem.xu), float(res.fun)


def _ga_seeds() -> None:
    cfg = parse_scenario((ROOT / "scenarios" / "rover_hills.yaml").read_text(), "rover_hills")
    assert isinstance(cfg, RoverConfig)
    problem = RoverProblem(cfg).single("f2")
    out: dict[str, Any] = {}
    for label, pop, gens, polish in (
        ("40x30", 40, 30, False),
        ("40x60", 40, 60, False),
        ("80x60", 80, 60, False),
        ("40x30+nelder-mead", 40, 30, True),
    ):
        best, cpu = [], 0.0
        for seed in range(1, 6):
            c = time.process_time()
            res = run_ga(problem, population=pop, generations=gens, seed=seed)
            ok = np.nonzero(res.feasible)[0]
            i = ok[np.argmin(res.F[ok, 0])] if len(ok) else int(np.argmin(res.F[:, 0]))
            f = float(res.F[i, 0])
            if polish:
                _, f = min(_polish(problem, res.X[i]), (res.X[i], f), key=lambda t: t[1])
            cpu += time.process_time() - c
            best.append(f)
        out[label] = {
            "best_f2": best,
            "spread": (max(best) - min(best)) / min(best),
            "cpu_s_per_seed": cpu / 5,
        }
        print(json.dumps({label: out[label]}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--png", type=Path, default=None, help="folder for terrain.png")
    ap.add_argument(
        "--scenario", type=Path, default=ROOT / "scenarios" / "rover_hills.yaml", help="default run"
    )
    ap.add_argument(
        "--agreement", action="store_true", help="the model against Exudyn (issue 21) only"
    )
    ap.add_argument("--ga-seeds", action="store_true", help="the GA's spread over seeds only")
    ap.add_argument(
        "--weights", action="store_true", help="the lecture's weight table over GA seeds 1-5"
    )
    ap.add_argument("--weights-scenarios", default="rover_hills", help="with --weights")
    ap.add_argument("--objectives", default="f1,f2,f3,f4", help="with --weights")
    ap.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override"
    )
    ap.add_argument(
        "--modes",
        default="rigid skid",
        help=f"with --agreement: comma-separated modes of {sorted(MODES)} or 'all'",
    )
    ap.add_argument(
        "--cases", default=None, help="with --agreement: comma-separated terrains (default all)"
    )
    args = ap.parse_args()
    if args.ga_seeds:
        _ga_seeds()
        return
    if args.weights:
        from tools.bench.rover_weights import run as weights_run

        split = lambda s: [x.strip() for x in s.split(",")]  # noqa: E731
        weights_run(split(args.weights_scenarios), split(args.objectives))
        return
    if args.agreement:
        modes = list(MODES) if args.modes == "all" else [m.strip() for m in args.modes.split(",")]
        unknown = [m for m in modes if m not in MODES]
        if unknown:
            ap.error(f"unknown mode(s) {unknown}; choose from {sorted(MODES)} or 'all'")
        cases = None if args.cases is None else [c.strip() for c in args.cases.split(",")]
        _agreement(args.set, modes, cases)
        return
    ga = _ga_512()
    problem, x = ga.pop("problem"), ga.pop("x")
    exu = _exudyn(problem, x)
    run = _default_run(args.scenario, args.png, args.set)
    rows = run.pop("table")
    table = [
        {"objective": r["optimised"], "value": r["objectives"][r["optimised"]]}
        | {"feasible": r["feasible"]}
        | r["weights"]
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
