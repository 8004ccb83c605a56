"""Benchmark of `cosim sweep`: a 100-point biped sweep serial, on 2 local workers, and on a
Dask LocalCluster of 2 worker processes.

    python -m tools.bench.sweep [--points 100]      # prints one JSON line

Each point is a whole biped run (GA 8 x 4, IPOPT 10 iterations, no walk, no recordings) over
a grid of step lengths and slopes. Figures: wall time of each way, the speed-up of 2 workers
over serial, and the Dask overhead per point (Dask wall minus local-pool wall, over the
points; also the mean of the points' own wall times on each). Taken on a 2-core machine
shared with other agents: CPU times of the points are printed beside the wall times.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from tools import sweep as sw

ROOT = Path(__file__).resolve().parents[2]
QUICK = [
    "ga.population=8",
    "ga.generations=4",
    "refine.max_iter=10",
    "verify.solutions=0",
    "terrain.type=slope",
]


def _points(n: int) -> list[dict]:
    lengths = np.linspace(0.1, 0.22, 10)
    angles = np.linspace(-0.12, 0.12, max(1, n // 10))
    pts = [
        {"gait.step_length": round(float(L), 4), "terrain.angle": round(float(a), 4)}
        for a in angles
        for L in lengths
    ]
    return pts[:n]


def _run(tmp: Path, name: str, points, **kw) -> tuple[float, list[dict]]:
    plan = sw.plan_sweep(
        ROOT / "scenarios" / "biped_flat.yaml",
        points,
        overrides=QUICK,
        out=tmp / name,
        mcap=False,
        plots=False,
    )
    t = time.perf_counter()
    rows = sw.run_sweep(plan, **kw)
    return time.perf_counter() - t, rows


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=100)
    args = parser.parse_args()
    from dask.distributed import LocalCluster

    points = _points(args.points)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        serial, rows_s = _run(tmp, "serial", points, workers=1)
        local, rows_l = _run(tmp, "local", points, workers=2)
        with LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster:
            dask, rows_d = _run(tmp, "dask", points, dask=cluster.scheduler_address)
    same = sw.without_timing(sw.table(rows_l)).equals(sw.without_timing(sw.table(rows_d)))
    same_serial = sw.without_timing(sw.table(rows_l)).equals(sw.without_timing(sw.table(rows_s)))

    def mean(rows, key):
        return round(float(np.mean([r.get(key, np.nan) for r in rows])), 3)

    n = len(points)
    print(
        json.dumps(
            {
                "bench": "sweep",
                "points": n,
                "ok": sum(r["status"] == "ok" for r in rows_l),
                "serial_s": round(serial, 2),
                "local_2_workers_s": round(local, 2),
                "dask_2_workers_s": round(dask, 2),
                "speedup_2_workers": round(serial / local, 3),
                "dask_overhead_per_point_s": round((dask - local) / n, 4),
                "point_wall_s_mean": {
                    "serial": mean(rows_s, "time.wall_s"),
                    "local": mean(rows_l, "time.wall_s"),
                    "dask": mean(rows_d, "time.wall_s"),
                },
                "point_cpu_s_mean": {
                    "serial": mean(rows_s, "time.cpu_s"),
                    "local": mean(rows_l, "time.cpu_s"),
                    "dask": mean(rows_d, "time.cpu_s"),
                },
                "dask_table_equals_local": same,
                "serial_table_equals_local": same_serial,
                "load": "2 cores shared with other agents",
            }
        )
    )


if __name__ == "__main__":
    main()
