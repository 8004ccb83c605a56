"""Benchmark of issue 4: lock-step co-simulation step rate with the example external controller.

    python -m tools.bench.lockstep              # prints one JSON line

swarm_capture.yaml (8 robots, 30 s of simulated time at 20 Hz control, the run continues after
the capture) simulated once with the built-in planner and once with `tools.agent`'s
planner answering over an in-process router on loopback (the agent in a second session, as an
external process would be). Reports control steps per second of wall time for both, the
per-step lock-step overhead, and whether both runs gave the same records.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from bridge.zenoh_cosim import AgentClient, lockstep_for
from bridge.zenoh_session import open_client, open_router
from optim.ga import run_ga
from sim.core.scenario import load_scenario
from sim.kinds.swarm.capture import Capture
from sim.kinds.swarm.kind import RemoteWheels, SwarmCaptureKind, places_from_solution
from sim.kinds.swarm.mission import Mission

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "swarm_capture.yaml"
EIGHT = ["robots.min=8", "robots.max=8", "sim.duration=30", "sim.stop_when_done=false"]


def _mission(config, places, controller=None):
    rng = np.random.default_rng(config.seed)
    t = time.perf_counter()
    res = Mission(config, places, (Capture,), rng, controller=controller).run()
    return res, time.perf_counter() - t


def main() -> None:
    config = load_scenario(SCENARIO, EIGHT)
    kind = SwarmCaptureKind(config)
    ga = run_ga(kind.problem, population=60, generations=60, seed=config.seed)
    places = places_from_solution(kind.problem.decode(ga.X[0]))

    local, local_s = _mission(config, places)
    router = open_router()
    sim, other = open_client(router.endpoint), open_client(router.endpoint)
    remote_cfg = load_scenario(SCENARIO, [*EIGHT, "controller.kind=zenoh"])
    agent = AgentClient(other.session, "bench-lockstep", "swarm", make_policy=kind.agent_policy)
    ctl = lockstep_for(remote_cfg, sim.session, "bench-lockstep")
    assert ctl is not None and ctl.wait_for_agent()
    time.sleep(0.2)
    try:
        remote, remote_s = _mission(remote_cfg, places, RemoteWheels(ctl))
    finally:
        ctl.close()
        agent.close()
        sim.close()
        other.close()
        router.close()
    steps = len(local.records)
    print(
        json.dumps(
            {
                "bench": "lockstep_swarm_capture",
                "robots": len(places.points),
                "control_steps": steps,
                "sim_time_s": round(local.duration, 2),
                "builtin_steps_per_s": round(steps / local_s),
                "lockstep_steps_per_s": round(len(remote.records) / remote_s),
                "lockstep_overhead_ms_per_step": round(1e3 * (remote_s - local_s) / steps, 3),
                "lockstep_real_time_factor": round(remote.duration / remote_s, 1),
                "same_records": local.records == remote.records,
            }
        )
    )


if __name__ == "__main__":
    main()
