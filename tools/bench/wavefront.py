"""Benchmark of issue 11's planner: fast marching on a 2048 x 2048 heightmap, and footstep
placement with the learned gait lookup per step.

    python -m tools.bench.wavefront            # prints one JSON line

Timings were taken on a 2-core machine shared with other work: the process's CPU times are
printed beside the wall times (wall suffers from the load, CPU less).

Figures: `skfmm.travel_time` (order 2) on 2048 x 2048 (a slope speed map, the lecture's
reference case, and the walk's own feature-based speed on a rough terrain with a ditch) and
the features themselves; the footstep placement of scenarios/biped_ditch.yaml per step and the
learned gait lookup per step (one batched SVR prediction for all steps, and one call per step).
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _timed(f, repeats: int = 3):
    wall, cpu, out = [], [], None
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = f()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu), out


def main() -> None:
    import skfmm

    from sim.core.scenario import load_scenario
    from sim.kinds.biped import learned
    from sim.kinds.biped.walk import footsteps as fs
    from sim.kinds.biped.walk import terrain as walk_terrain

    n, res = 2048, 0.01
    X, Y = np.meshgrid(np.arange(n) * res, np.arange(n) * res)
    phi = np.hypot(X - 18.0, Y - 18.0) - 0.05
    slope_speed = 1.0 / (1.0 + (0.1 * X) ** 2)  # a plain slope speed map
    fmm_slope = _timed(lambda: skfmm.travel_time(phi, slope_speed, dx=float(res), order=2))
    # the walk's own speed map on a big ditch-and-rough terrain (the same code as a run)
    big = load_scenario(
        ROOT / "scenarios" / "biped_ditch.yaml",
        [
            "terrain.size=[20.47, 20.47]",
            "terrain.resolution=0.01",
            "goal=[18.0, 18.0]",
            "terrain.roughness.amplitude=0.004",
        ],
    )
    t, c = time.perf_counter(), time.process_time()
    ground = walk_terrain.build(big)
    features = (time.perf_counter() - t, time.process_time() - c)
    speed = fs.speed_map(ground, big)
    fmm_walk = _timed(lambda: fs.arrival_time(ground, big, speed))

    cfg = load_scenario(ROOT / "scenarios" / "biped_ditch.yaml")
    g = walk_terrain.build(cfg)
    T = fs.arrival_time(g, cfg)
    path = fs.descend(T, g, cfg.start, cfg.goal, cfg.footsteps.goal_tol / 2)
    place = _timed(lambda: fs.plan_footsteps(g, cfg, path), repeats=5)
    steps = place[2].steps
    model = learned.shipped("svr")
    D = np.array([s.descriptors for s in steps])
    batched = _timed(lambda: model.gait(D), repeats=20)
    single = _timed(lambda: [model.gait(d[None]) for d in D], repeats=5)
    k = len(steps)
    out = {
        "bench": "wavefront",
        "grid": [n, n],
        "fmm_slope_s": round(fmm_slope[0], 3),
        "fmm_slope_cpu_s": round(fmm_slope[1], 3),
        "fmm_walk_speed_s": round(fmm_walk[0], 3),
        "fmm_walk_speed_cpu_s": round(fmm_walk[1], 3),
        "features_s": round(features[0], 3),
        "features_cpu_s": round(features[1], 3),
        "target_fmm_s": 1.5,
        "ditch_steps": k,
        "footstep_placement_ms_per_step": round(1e3 * place[0] / k, 3),
        "footstep_placement_cpu_ms_per_step": round(1e3 * place[1] / k, 3),
        "footholds_refused": place[2].rejected,
        "gait_lookup_batched_ms_per_step": round(1e3 * batched[0] / k, 4),
        "gait_lookup_batched_cpu_ms_per_step": round(1e3 * batched[1] / k, 4),
        "gait_lookup_single_ms_per_step": round(1e3 * single[0] / k, 3),
        "target_ms_per_step": 1.0,
        "load": "2 cores shared with other agents",
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
