"""Benchmark of issue 25's ditch target: biped_ditch's whole run <= 30 s (quiet machine).

    python -m tools.bench.biped_ditch                 # the refinement, both ways, back to back
    python -m tools.bench.biped_ditch --run           # and the whole run (MCAP, Rerun, plots)
    python -m tools.bench.biped_ditch --no-refinement --run --baseline ../main   # against main

The refinement of the walk's footsteps from the learned gaits, as the runner does it
(`refine_stages(problem.refinement(x))`: every step in one NLP) against solving each step's
own NLP one after the other (measured here, not used by the kind), on the same kind
(footsteps planned once, the steps' CasADi functions built before either): CPU and wall
seconds, IPOPT iterations, W, feasible. With --run the whole scenario through the runner,
its stages' times (result.json `timing`) and the CPU time of this process and of its
children (the Rerun writer). The machine is shared: CPU seconds are the figure to compare
with the quiet target (2 cores: the Rerun writer runs beside the run).
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from sim.core.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "biped_ditch.yaml"


def _timed(f):
    wall, cpu = time.perf_counter(), time.process_time()
    out = f()
    return out, round(time.process_time() - cpu, 2), round(time.perf_counter() - wall, 2)


def refinement(path: Path, sets: list[str]) -> dict:
    from optim.refine import refine_stages
    from sim.kinds.biped.walk.kind import WalkKind

    config = load_scenario(path, sets)
    kind, cpu, wall = _timed(lambda: WalkKind(config))
    problem = kind.problem
    x = problem.warm_start()[0]
    seed = problem.evaluate(x[None])
    out = {
        "bench": "biped_ditch",
        "scenario": path.name,
        "steps": len(problem.problems),
        "kind_cpu_s": cpu,
        "seed_W": round(float(seed.F[0, 0]), 3),
        "seed_feasible": bool(seed.feasible[0]),
    }
    max_iter = config.refine.max_iter
    _ = [p.smooth for p in problem.problems]  # both ways use the steps' CasADi functions
    ways = {
        "joint": lambda: refine_stages(problem.refinement(x), problem.objectives, max_iter),
        "per_step": lambda: _per_step(problem, x, max_iter),
    }
    for name, run in ways.items():
        r, cpu, wall = _timed(run)
        out[name] = {
            "cpu_s": cpu,
            "wall_s": wall,
            "W": round(float(r.F[0]), 3),
            "feasible": r.feasible,
            "improved": r.improved,
            "iterations": r.iterations,
            "status": r.status,
        }
    out["refine_cpu_ratio_per_step_over_joint"] = round(
        out["per_step"]["cpu_s"] / max(out["joint"]["cpu_s"], 1e-9), 2
    )
    return out


def _per_step(problem, x, max_iter: int):
    """The other way, measured here only: each footstep's own NLP refined from its learned
    gait (never worse than its own seed), one after the other; W and feasibility of the
    walk at the end."""
    from optim.refine import refine_stages
    from sim.kinds.biped.refine import parameters

    parts, iterations = [], 0
    for p, xk in zip(problem.problems, problem.split(x), strict=True):
        r = refine_stages(p.refinement(xk[0], dense=1), p.objectives, max_iter)
        parts.append(parameters(p, r.w))
        iterations += r.iterations
    X = np.concatenate(parts)
    ev = problem.evaluate(X[None])
    return SimpleNamespace(
        F=ev.F[0],
        feasible=bool(ev.feasible[0]),
        improved=True,
        iterations=iterations,
        status="per step",
    )


def whole_run(path: Path, sets: list[str]) -> dict:
    from tools.runner import RunOptions, run_scenario

    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    with tempfile.TemporaryDirectory() as tmp:
        res, cpu, wall = _timed(
            lambda: run_scenario(path, RunOptions(out=Path(tmp) / "run", overrides=sets))
        )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    child_cpu = after.ru_utime + after.ru_stime - children.ru_utime - children.ru_stime
    result = res.result
    walked = next((s for s in result["solutions"] if s.get("verification")), {})
    v = walked.get("verification") or {}
    return {
        "bench": "biped_ditch_run",
        "set": sets,
        "cpu_s": cpu,
        "children_cpu_s": round(child_cpu, 2),
        "wall_s": wall,
        "timing": {k: round(t, 2) for k, t in result["timing"].items() if isinstance(t, float)},
        "W": walked.get("work"),
        "fell": v.get("fell"),
        "steps_walked": v.get("steps_walked"),
        "final_distance_to_goal": v.get("final_distance_to_goal"),
        "parked_share": v.get("parked_share"),
        "parked_touching": v.get("parked_touching"),
        "target_s": 30.0,
    }


_BASELINE = """
import json, sys, tempfile, time
from pathlib import Path
from tools.runner import RunOptions, run_scenario
path, sets = json.loads(sys.argv[1])
with tempfile.TemporaryDirectory() as tmp:
    t = time.process_time()
    res = run_scenario(Path(path), RunOptions(out=Path(tmp) / "run", overrides=sets))
    print(json.dumps({"cpu_s": time.process_time() - t, "timing": res.result["timing"]}))
"""


def baseline_run(checkout: Path, path: Path, sets: list[str]) -> dict:
    """The whole run with another checkout's code (e.g. the main branch), a process of its
    own: its CPU time, its children's (the Rerun writer) and its stages' times."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(checkout))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _BASELINE, json.dumps([str(path), sets])],
        cwd=checkout,
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    wall = time.perf_counter() - wall
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    total = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    got = json.loads(out.stdout.strip().splitlines()[-1])
    return {
        "bench": "biped_ditch_run_baseline",
        "checkout": checkout.name,
        "cpu_s": round(got["cpu_s"], 2),
        "children_cpu_s": round(total - got["cpu_s"], 2),
        "wall_s": round(wall, 2),
        "timing": {k: round(t, 2) for k, t in got["timing"].items() if isinstance(t, float)},
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("scenario", nargs="?", type=Path, default=SCENARIO)
    parser.add_argument("--set", dest="sets", action="append", default=[])
    parser.add_argument("--run", action="store_true", help="also the whole run")
    parser.add_argument("--old", action="store_true", help="with --run: also without parking")
    parser.add_argument("--no-refinement", action="store_true", help="skip the NLP comparison")
    parser.add_argument("--baseline", type=Path, help="with --run: also another checkout's run")
    args = parser.parse_args()
    if not args.no_refinement:
        print(json.dumps(refinement(args.scenario, args.sets)), flush=True)
    if args.run:
        if args.baseline is not None:
            scenario = args.scenario.resolve()
            print(json.dumps(baseline_run(args.baseline, scenario, args.sets)), flush=True)
        if args.old:
            old = [*args.sets, "verify.contact_parking=false"]
            print(json.dumps(whole_run(args.scenario, old)), flush=True)
        print(json.dumps(whole_run(args.scenario, args.sets)), flush=True)


if __name__ == "__main__":
    main()
