"""Benchmark of issue 25: the swarm run's simulate stage as a real-time factor.

    python -m tools.bench.swarm_stage                  # prints one JSON line
    python -m tools.bench.swarm_stage --before TREE    # also another source tree's figure

swarm_capture.yaml with 8 robots for 30 s of simulated time (the run continues after the
capture), a small GA (the stage measured comes after it), recorded to MCAP and Rerun as
`cosim run` does, no pictures, in a fresh process: simulated seconds over the wall seconds of
the run's simulate stage (`timing.verify_s`: the mission, its frames and their writing to
the recordings), `--repeat` times (default 3) alternating with `--before`'s tree, medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "swarm_capture.yaml"
SETS = [
    "robots.min=8",
    "robots.max=8",
    "sim.duration=30",
    "sim.stop_when_done=false",
    "ga.population=12",
    "ga.generations=3",
]
ONE_RUN = """
import json, sys
from pathlib import Path
from tools.runner import RunOptions, run_scenario
opts = RunOptions(out=Path(sys.argv[2]), plots=False, overrides=sys.argv[3:])
out = run_scenario(sys.argv[1], opts)
sim = [s["verification"] for s in out.result["solutions"] if s["verification"]][0]
print(json.dumps({"verify_s": out.result["timing"]["verify_s"], "sim_s": sim["sim_time"]}))
"""


def _stage(tree: Path) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-c", ONE_RUN, str(SCENARIO), f"{tmp}/r", *SETS]
        env = dict(os.environ, PYTHONPATH=str(tree))
        done = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=tree, env=env)
        return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", type=Path, help="another source tree, timed in the same rounds")
    args = ap.parse_args()
    trees = {"after": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    samples: dict[str, list[dict[str, float]]] = {k: [] for k in trees}
    load = [os.getloadavg()[0]]
    for _ in range(args.repeat):
        for key, tree in trees.items():
            samples[key].append(_stage(tree))
        load.append(os.getloadavg()[0])
    out: dict[str, object] = {"bench": "swarm_simulate_stage", "robots": 8}
    for key, runs in samples.items():
        wall = statistics.median(r["verify_s"] for r in runs)
        sim = statistics.median(r["sim_s"] for r in runs)
        out[f"sim_s_{key}"] = round(sim, 2)
        out[f"stage_s_{key}"] = round(wall, 2)
        out[f"real_time_factor_{key}"] = round(sim / wall, 1)
    out["target_real_time_factor"] = 30
    out["samples_stage_s"] = {k: [round(r["verify_s"], 2) for r in v] for k, v in samples.items()}
    out["load_avg_1min"] = [round(v, 2) for v in load]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
