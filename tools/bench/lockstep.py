"""Benchmark of issue 4: lock-step co-simulation step rate with the example external controller.

    python -m tools.bench.lockstep              # prints one JSON line

swarm_capture.yaml (8 robots, 30 s of simulated time at 20 Hz control, the run continues after
the capture) simulated once with the built-in planner and once with `tools.agent`'s
planner answering over an in-process router on loopback (the agent in a second session, as an
external process would be). Reports control steps per second of wall time for both, the
per-step lock-step overhead, and whether both runs gave the same records. The overhead two
ways: the missions' wall-time difference per step (noisy under load: it carries the whole
integration's variance), and measured at the step itself (`*_direct`): the wall time the
simulation spends in the lock-step call less the time the agent spends in its policy. Each
mission runs
`REPEAT` times, interleaved (machine load drifts alike over all), medians reported; also the
lock-step with the action checked by jsonschema alone, as before issue 25 (`*_jsonschema`).
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import time
import timeit
from pathlib import Path

import numpy as np
from jsonschema.exceptions import best_match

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
REPEAT = 3


class _SlowCheck:
    """The action check as before issue 25: jsonschema on every step (no compiled fast path)."""

    def is_valid(self, action) -> bool:
        raise NotImplementedError  # RemoteAgent falls back to jsonschema


class _Timed:
    """Adds up the wall seconds spent in the wrapped callable."""

    def __init__(self, fn) -> None:
        self.fn, self.seconds = fn, 0.0

    def __call__(self, *args):
        t = time.perf_counter()
        try:
            return self.fn(*args)
        finally:
            self.seconds += time.perf_counter() - t

    def __getattr__(self, name):
        return getattr(self.fn, name)


def _us(fn, n: int = 500) -> float:
    return 1e6 * timeit.timeit(fn, number=n) / n


def _first_obs(config, places) -> dict:
    """The observation of a mission's first control step (what the agent answers)."""
    seen: list[dict] = []

    def grab(step, t, obs):
        seen.append(obs)
        raise StopIteration

    with contextlib.suppress(StopIteration):
        _mission(config, places, RemoteWheels(grab))
    return seen[0]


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

    router = open_router()
    sim, other = open_client(router.endpoint), open_client(router.endpoint)
    remote_cfg = load_scenario(SCENARIO, [*EIGHT, "controller.kind=zenoh"])
    policies: list[_Timed] = []

    def make_policy():
        policies.append(_Timed(kind.agent_policy()))
        return policies[-1]

    agent = AgentClient(other.session, "bench-lockstep", "swarm", make_policy=make_policy)
    ctl = lockstep_for(remote_cfg, sim.session, "bench-lockstep")
    assert ctl is not None and ctl.wait_for_agent()
    fast = ctl._fast
    time.sleep(0.2)
    times: dict[str, list[float]] = {"local": [], "remote": [], "slow": []}
    direct: dict[str, list[float]] = {"remote": [], "slow": []}
    same = True
    try:
        for _ in range(REPEAT):  # interleaved: load drifts hit all three alike
            local, s = _mission(config, places)
            times["local"].append(s)
            runs = {}
            for key, check in (("remote", fast), ("slow", _SlowCheck())):
                ctl._fast = check
                timed, first = _Timed(ctl), len(policies)
                runs[key], s = _mission(remote_cfg, places, RemoteWheels(timed))
                times[key].append(s)
                in_policy = sum(p.seconds for p in policies[first:])
                direct[key].append((timed.seconds - in_policy) / len(runs[key].records))
            remote, slow = runs["remote"], runs["slow"]
            same = same and local.records == remote.records == slow.records
    finally:
        ctl.close()
        agent.close()
        sim.close()
        other.close()
        router.close()
    local_s, remote_s, slow_s = (statistics.median(times[k]) for k in ("local", "remote", "slow"))
    # the per-step action check alone, on the agent's first answer (CPU-bound: load-proof)
    action = kind.agent_policy()(0, 0.0, _first_obs(remote_cfg, places))
    check_us = {
        "compiled": _us(lambda: fast.is_valid(action)),
        "jsonschema": _us(lambda: best_match(ctl._validator.iter_errors(action))),
    }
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
                "target_lockstep_overhead_ms_per_step": 0.5,
                "lockstep_overhead_ms_per_step_jsonschema": round(
                    1e3 * (slow_s - local_s) / steps, 3
                ),
                "lockstep_overhead_ms_per_step_direct": round(
                    1e3 * statistics.median(direct["remote"]), 3
                ),
                "lockstep_overhead_ms_per_step_direct_jsonschema": round(
                    1e3 * statistics.median(direct["slow"]), 3
                ),
                "action_check_us_compiled": round(check_us["compiled"], 1),
                "action_check_us_jsonschema": round(check_us["jsonschema"], 1),
                "samples_s": {k: [round(v, 3) for v in vs] for k, vs in times.items()},
                "load_avg_1min": round(os.getloadavg()[0], 2),
                "same_records": same,
            }
        )
    )


if __name__ == "__main__":
    main()
