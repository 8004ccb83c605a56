"""Runs scenarios with `cosim run --foxglove --wait-subscribers`, watched by the official
Foxglove ws-protocol client (`client.mjs`, `@foxglove/ws-protocol` over the spec's
`foxglove.websocket.v1`), and compares every topic's message count with the run's MCAP.

    (cd tools/foxglove_check && npm install)   # once: node_modules/ is git-ignored
    python -m tools.foxglove_check scenarios/grasp_form_rectangle.yaml scenarios/rover_hills.yaml

Each scenario runs at a tiny budget (the test suite's, then its kind's smoke settings) unless
`--full`. Exit 1 when a topic's counts differ, a topic is not announced or the server said
"Unknown channel".
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from bridge.mcap_read import inspect
from bridge.zenoh_session import free_port

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
TINY = ["ga.population=16", "ga.generations=6", "refine.solutions=1", "verify.solutions=1"]


def _tiny(scenario: Path) -> list[str]:
    from sim.core import registry
    from sim.core.scenario import load_scenario

    return TINY + list(registry.spec(load_scenario(scenario).kind).smoke)


def check(scenario: Path, overrides: list[str], work: Path) -> tuple[bool, list[str]]:
    """Run `scenario` watched by the official client; (all equal, report lines)."""
    port = free_port()
    out = work / scenario.stem
    run = [sys.executable, "-m", "tools.cli", "run", str(scenario), "--out", str(out)]
    run += ["--no-rerun", "--foxglove", "--foxglove-port", str(port), "--wait-subscribers", "120"]
    run += [f"--set={s}" for s in overrides]
    proc = subprocess.Popen(run, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    client = subprocess.run(
        ["node", str(HERE / "client.mjs"), f"ws://127.0.0.1:{port}", "120"],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    if client.returncode != 0:
        proc.terminate()  # no client will come: the run need not wait for one
    _, err = proc.communicate(timeout=1800)
    if proc.returncode != 0 or client.returncode != 0:
        return False, [
            f"{scenario.name}: run exit {proc.returncode}, client exit "
            f"{client.returncode}: {err.decode()[-800:]} {client.stderr[-800:]}"
        ]
    got = json.loads(client.stdout.strip().splitlines()[-1])
    mcap = {t.topic: t.message_count for t in inspect(out / "recording.mcap").topics}
    ok = not got["statuses"] and not got["errors"]
    lines = [f"{scenario.name} (client subprotocol {got['subprotocol']}):"]
    lines.append(f"  {'topic':28} {'client':>7} {'MCAP':>7}")
    for topic in sorted(set(mcap) | set(got["counts"])):
        n, m = got["counts"].get(topic), mcap.get(topic, 0)
        same = n == m
        ok &= same
        shown = "not announced" if n is None else str(n)
        lines.append(f"  {topic:28} {shown:>7} {m:>7}{'' if same else '  <-- differs'}")
    for s in got["statuses"] + got["errors"]:
        lines.append(f"  server/client said: {s}")
    return ok, lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.foxglove_check")
    parser.add_argument("scenarios", nargs="+", type=Path)
    parser.add_argument("--full", action="store_true", help="the scenarios' own budgets")
    args = parser.parse_args(argv)
    if not (HERE / "node_modules" / "@foxglove" / "ws-protocol").is_dir():
        print("run `npm install` in tools/foxglove_check first", file=sys.stderr)
        return 2
    all_ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for scenario in args.scenarios:
            ok, lines = check(scenario, [] if args.full else _tiny(scenario), Path(tmp))
            all_ok &= ok
            print("\n".join(lines), flush=True)
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
