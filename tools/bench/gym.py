"""Benchmark of issue 27: Gymnasium env steps per second against the kind's own simulate loop.

    python -m tools.bench.gym              # prints one JSON line
    python -m tools.bench.gym --repeat 9   # best of nine of each (default five)

For rover (rover_hills.yaml, 20 s of driving) and swarm_capture (swarm_capture.yaml), the
same solution (the scenario's first, at the kinds' smoke GA budget) is simulated

- `builtin`: `kind.simulate(solution, ...)` with the kind's own controller inside the loop;
- `gym_json`: `cosim/<kind>-v0`, the kind's own controller (`agent_policy`) answering each
  `step()` with a JSON action (what a scripted policy does);
- `gym_space`: the same, the action first encoded into the action space (what learning code
  hands over: numpy arrays in a Dict).

Reported per kind: control steps per second of wall time, and the API's cost as the extra
wall time and the extra CPU time of the process over `builtin` (target <= 10 %; the CPU
figure holds on a machine shared with other jobs, the wall figure does not). Best of
`--repeat` interleaved runs each. Then `gymnasium.make_vec(...,
vectorization_mode="async")` with 1 and 2 envs against one env in-process (random actions,
swarm_capture): env steps per second summed over the envs, on this machine's cores.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import gymnasium

import tools.gym  # registers the envs
from sim.core import registry

SCENARIOS = {
    "rover": ("scenarios/rover_hills.yaml", ["verify.max_time=20"]),
    "swarm_capture": ("scenarios/swarm_capture.yaml", ["sim.stop_when_done=false"]),
}


def _quick(kind: str) -> list[str]:
    """The kind's smoke GA budget, not its shortened simulation (that is what we time)."""
    return [s for s in registry.spec(kind).smoke if s.startswith(("ga.", "refine."))]


def _episode(env: Any, through_space: bool) -> tuple[int, float, float, dict[str, Any]]:
    u = env.unwrapped
    policy = u.kind.agent_policy()
    t, cpu = time.perf_counter(), time.process_time()
    _, info = env.reset(seed=0)
    n = 0
    while True:
        action = policy(n, info["obs"]["t"], info["obs"])
        if through_space:
            action = u._act_field.encode(action)
        _, _, terminated, truncated, info = env.step(action)
        n += 1
        if terminated or truncated:
            wall, cpu = time.perf_counter() - t, time.process_time() - cpu
            return n, wall, cpu, info["summary"]


def bench_kind(kind: str, repeat: int) -> dict[str, Any]:
    scenario, more = SCENARIOS[kind]
    env = gymnasium.make(
        tools.gym.env_id(kind),
        scenario=scenario,
        overrides=[*_quick(kind), *more],
        disable_env_checker=True,
    )
    u = env.unwrapped
    out: dict[str, Any] = {}
    try:
        builtin, json_runs, space_runs = [], [], []
        for _ in range(repeat):  # interleaved: a load that comes and goes hits all three
            k = registry.kind_class(kind)(u.config)
            t, cpu = time.perf_counter(), time.process_time()
            sim = k.simulate(u.solution, 0, 0.0)
            builtin.append((time.perf_counter() - t, time.process_time() - cpu))
            json_runs.append(_episode(env, False))
            space_runs.append(_episode(env, True))
    finally:
        env.close()
    steps = json_runs[0][0]
    base = min(b[0] for b in builtin)
    base_cpu = min(b[1] for b in builtin)
    out["steps"] = steps
    out["builtin_steps_per_s"] = round(steps / base, 1)
    for name, runs in (("gym_json", json_runs), ("gym_space", space_runs)):
        best = min(r[1] for r in runs)
        best_cpu = min(r[2] for r in runs)
        out[f"{name}_steps_per_s"] = round(steps / best, 1)
        out[f"{name}_cost_pct"] = round(100 * (best / base - 1), 1)
        # CPU time of the process: what the API costs, whatever else the machine runs
        out[f"{name}_cpu_cost_pct"] = round(100 * (best_cpu / base_cpu - 1), 1)
        out[f"{name}_cpu_us_per_step"] = round(1e6 * (best_cpu - base_cpu) / steps, 1)
    same = {json.dumps(r[3], sort_keys=True) for r in json_runs + space_runs}
    out["same_summary_as_builtin"] = same == {json.dumps(sim.summary, sort_keys=True)}
    return out


def bench_async(kind: str, steps: int) -> dict[str, Any]:
    """Random actions: in one process (`in_process`), then `make_vec` async with 1 and 2 envs
    (env steps per second summed over the envs)."""
    scenario, more = SCENARIOS[kind]
    kwargs = {"scenario": scenario, "overrides": [*_quick(kind), *more], "info_json": False}
    env = gymnasium.make(tools.gym.env_id(kind), disable_env_checker=True, **kwargs)
    try:
        env.reset(seed=0)
        env.action_space.seed(0)
        actions = [env.action_space.sample() for _ in range(steps)]  # drawn before timing
        t = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        rates = {"in_process_steps_per_s": round(steps / (time.perf_counter() - t), 1)}
    finally:
        env.close()
    for n in (1, 2):
        vec = gymnasium.make_vec(
            tools.gym.env_id(kind), num_envs=n, vectorization_mode="async", **kwargs
        )
        try:
            vec.reset(seed=0)
            vec.action_space.seed(0)
            batches = [vec.action_space.sample() for _ in range(steps)]
            t = time.perf_counter()
            for batch in batches:
                vec.step(batch)
            rates[f"async_{n}_env_steps_per_s"] = round(n * steps / (time.perf_counter() - t), 1)
        finally:
            vec.close()
    rates["async_2_over_1"] = round(
        rates["async_2_env_steps_per_s"] / rates["async_1_env_steps_per_s"], 2
    )
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--async-steps", type=int, default=400)
    args = parser.parse_args()
    result: dict[str, Any] = {"benchmark": "gym", "cores": os.cpu_count()}
    for kind in SCENARIOS:
        result[kind] = bench_kind(kind, args.repeat)
    result["async"] = {"kind": "swarm_capture"} | bench_async("swarm_capture", args.async_steps)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
