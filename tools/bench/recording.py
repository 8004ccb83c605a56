"""Benchmark of issue 25: what recording costs a run, as a ratio.

    python -m tools.bench.recording                     # prints one JSON line
    python -m tools.bench.recording --before TREE       # also another source tree's figure
    python -m tools.bench.recording --scenario scenarios/swarm_capture.yaml --set robots.min=8

The same run (grasp_form_rectangle by default, no pictures) in a fresh process with MCAP and
Rerun recording (`recording.mcap`, `recording.rrd` by the Rerun process) against with
neither, alternating, `--repeat` times (default 3); the ratio of the median wall times. With
`--before TREE` (an older commit's files, e.g. `git archive` of it unpacked) that tree's pair
is timed in the same rounds, so both ratios share the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path

from tools.bench.grasp_run import _timed

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
ONE_RUN = """
import sys
from pathlib import Path
from tools.runner import RunOptions, run_scenario
on = sys.argv[3] == "on"
opts = RunOptions(out=Path(sys.argv[2]), mcap=on, rerun=on, plots=False, overrides=sys.argv[4:])
run_scenario(sys.argv[1], opts)
"""


def _run(tree: Path, scenario: Path, record: bool, sets: list[str]) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-c", ONE_RUN, str(scenario), f"{tmp}/r"]
        return _timed([*cmd, "on" if record else "off", *sets], tree)[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--scenario", type=Path, default=SCENARIO)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--before", type=Path, help="another source tree, timed in the same rounds")
    args = ap.parse_args()
    trees = {"after": ROOT} | ({"before": args.before.resolve()} if args.before else {})
    scenario = args.scenario.resolve()
    samples: dict[str, list[float]] = {}
    load = [os.getloadavg()[0]]
    for _ in range(args.repeat):
        for key, tree in trees.items():
            for record in (True, False):
                name = f"{key}_{'on' if record else 'off'}"
                samples.setdefault(name, []).append(_run(tree, scenario, record, args.sets))
        load.append(os.getloadavg()[0])
    med = {k: statistics.median(v) for k, v in samples.items()}
    out: dict[str, object] = {"bench": "recording_overhead", "scenario": scenario.stem}
    for key in trees:
        out[f"run_s_recording_on_{key}"] = round(med[f"{key}_on"], 2)
        out[f"run_s_recording_off_{key}"] = round(med[f"{key}_off"], 2)
        out[f"recording_overhead_{key}"] = round(med[f"{key}_on"] / med[f"{key}_off"], 3)
    out["target_recording_overhead"] = 1.05
    out["samples_s"] = {k: [round(x, 2) for x in v] for k, v in samples.items()}
    out["load_avg_1min"] = [round(v, 2) for v in load]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
