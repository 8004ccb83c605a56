"""Benchmark of issue 25: grasp_form_rectangle's whole run against the same GA as a process
of its own, as a ratio.

    python -m tools.bench.grasp_run                  # prints one JSON line
    python -m tools.bench.grasp_run --before TREE    # also the run from another source tree

`cosim run scenarios/grasp_form_rectangle.yaml` (fresh process, MCAP, Rerun, pictures, the
yardstick) against a fresh interpreter that loads the scenario and runs `optim.ga.run_ga` on
the same problem and budget (`tools.bench.grasp_exact.BARE_GA`), alternating, `--repeat`
times (default 3), medians of wall and CPU seconds (the CPU of the run counts its helper
processes). With `--before TREE` (a checkout of an older commit, e.g. `git archive` of it
unpacked) that tree's run is timed in the same rounds, so both ratios share the load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tools.bench.grasp_exact import BARE_GA

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "grasp_form_rectangle.yaml"


def _cpu_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _timed(cmd: list[str], tree: Path) -> tuple[float, float]:
    """(wall, CPU) seconds of `cmd` run with `tree` first on the import path."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    t, c = time.perf_counter(), _cpu_children()
    subprocess.run(cmd, check=True, capture_output=True, cwd=tree, env=env)
    return time.perf_counter() - t, _cpu_children() - c


def _run(tree: Path) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "tools.cli", "run", str(SCENARIO), "--out", f"{tmp}/r"]
        return _timed(cmd, tree)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--before", type=Path, help="another source tree, timed in the same rounds")
    args = ap.parse_args()
    trees = {"after": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    samples: dict[str, list[tuple[float, float]]] = {k: [] for k in [*trees, "ga"]}
    load = [os.getloadavg()[0]]
    for _ in range(args.repeat):
        for key, tree in trees.items():
            samples[key].append(_run(tree))
        samples["ga"].append(_timed([sys.executable, "-c", BARE_GA, str(SCENARIO)], ROOT))
        load.append(os.getloadavg()[0])
    med = {k: [statistics.median(s[i] for s in v) for i in (0, 1)] for k, v in samples.items()}
    out: dict[str, object] = {"bench": "grasp_run_vs_ga", "repeat": args.repeat}
    out["bare_ga_process_s"] = round(med["ga"][0], 2)
    for key in trees:
        out[f"run_s_{key}"] = round(med[key][0], 2)
        out[f"ratio_{key}"] = round(med[key][0] / med["ga"][0], 2)
        out[f"ratio_cpu_{key}"] = round(med[key][1] / med["ga"][1], 2)
    out["target_ratio"] = 1.5
    out["samples_wall_s"] = {k: [round(s[0], 2) for s in v] for k, v in samples.items()}
    out["load_avg_1min"] = [round(v, 2) for v in load]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
