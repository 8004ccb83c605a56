"""Benchmark of issue 3: swarm_capture.yaml with 8 robots for 30 s of simulated time.

    python -m tools.bench.swarm_capture         # prints one JSON line

Figures: wall time of the placement GA on the scenario as written (N free in its range) and
with N fixed to 8; the Exudyn run of 8 robots for 30 s of simulated time (the run continues
after the capture), its real-time factor on one core, and how that wall time splits between
the integration and the per-control-step Python (supervisor, controller, records). Frames are
built as the kind does, and timed separately.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from optim.ga import run_ga
from sim.core.scenario import load_scenario
from sim.kinds.swarm import mission as swarm_mission
from sim.kinds.swarm.kind import SwarmCaptureKind, places_from_solution

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "swarm_capture.yaml"
EIGHT = ["robots.min=8", "robots.max=8", "sim.duration=30", "sim.stop_when_done=false"]


def _ga(config) -> tuple[dict, float, int]:
    kind = SwarmCaptureKind(config)
    t = time.perf_counter()
    res = run_ga(
        kind.problem,
        population=config.ga.population,
        generations=config.ga.generations,
        seed=config.seed,
    )
    wall = time.perf_counter() - t
    return kind.problem.decode(res.X[0]), wall, int(res.X[0].sum())


def main() -> None:
    free = load_scenario(SCENARIO)
    _, ga_free_s, n_free = _ga(free)
    config = load_scenario(SCENARIO, EIGHT)
    solution, ga_eight_s, n_eight = _ga(config)
    kind = SwarmCaptureKind(config)
    control_s = [0.0]
    original = swarm_mission.Mission._control

    def timed(self, s):
        t = time.perf_counter()
        try:
            return original(self, s)
        finally:
            control_s[0] += time.perf_counter() - t

    swarm_mission.Mission._control = timed
    try:
        t = time.perf_counter()
        res = kind.run_mission(places_from_solution(solution))
        sim_wall = time.perf_counter() - t
    finally:
        swarm_mission.Mission._control = original
    t = time.perf_counter()
    frames = kind.scene_builder().frames(res.records, 0.0, 0)
    frames_s = time.perf_counter() - t
    out = {
        "bench": "swarm_capture",
        "ga_wall_s": round(ga_free_s, 3),
        "ga_robots": n_free,
        "ga_population": free.ga.population,
        "ga_generations": free.ga.generations,
        "ga_wall_s_n8": round(ga_eight_s, 3),
        "robots": n_eight,
        "sim_time_s": round(res.duration, 3),
        "sim_wall_s": round(sim_wall, 3),
        "real_time_factor": round(res.duration / sim_wall, 1),
        "control_python_s": round(control_s[0], 3),
        "integration_s": round(sim_wall - control_s[0], 3),
        "frames": len(frames),
        "frames_build_s": round(frames_s, 3),
        "capture_time_s": res.summary["capture_time"],
        "max_penetration_m": max(res.summary["max_penetration"].values()),
        "step_s": config.sim.step,
        "control_hz": config.sim.control_hz,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
