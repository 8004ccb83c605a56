"""Benchmark of Dask's overhead on a sweep: N points of the biped sweep of
`tools.bench.sweep` (GA 8 x 4, IPOPT 10 iterations, no walk, no recordings) on a local pool
of 2 spawned processes, then on a cluster of `dask scheduler` and 2 `dask worker` processes
(1 thread each) on loopback: the CLI users run, not an in-process LocalCluster.

    python -m tools.bench.sweep_dask [--points 30] [--order local,dask]   # one JSON line

Each way's cost outside the points = its wall x 2 workers / N less the mean of its points'
own wall times (`time.wall_s`: the run inside `run_point`), per point: scheduling, moving
the job and the row, process start. Dask's overhead per point = Dask's outside cost less
the pool's; its share = that over the pool's mean point time (target <= 5 %). Taken this
way, a point slowed by other load on the machine counts for neither; the plain wall-clock
difference is printed beside it. The cluster is up with both workers before the clock starts (as a
user's cluster is); both ways pay their processes' imports at their first point. The
tables of the two ways are compared less timing.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from tools import sweep as sw
from tools.bench.sweep import _points, _run

WORKERS = 2


@contextmanager
def dask_cluster(workers: int, log: Path):
    """`dask scheduler` and `workers` x `dask worker` on a free loopback port; its address."""
    from dask.distributed import Client

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    with log.open("w") as out:
        try:
            for args in [["scheduler", "--host", "127.0.0.1", "--port", str(port)]] + [
                ["worker", address, "--nworkers", "1", "--nthreads", "1"]
            ] * workers:
                cmd = [sys.executable, "-m", "dask", *args, "--no-dashboard"]
                procs.append(subprocess.Popen(cmd, stdout=out, stderr=out, env=os.environ))
            with Client(address, timeout=300) as client:
                client.wait_for_workers(workers, timeout=300)
            yield address
        finally:
            for p in reversed(procs):
                p.terminate()
            for p in procs:
                p.wait(60)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--points", type=int, default=30)
    parser.add_argument("--order", default="local,dask", help="which runs first")
    args = parser.parse_args()
    points = _points(args.points)
    n = len(points)
    walls: dict[str, float] = {}
    rows: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for way in args.order.split(","):
            if way == "local":
                walls[way], rows[way] = _run(tmp, way, points, workers=WORKERS)
            else:
                with dask_cluster(WORKERS, tmp / "dask.log") as address:
                    walls[way], rows[way] = _run(tmp, way, points, dask=address)
    same = sw.without_timing(sw.table(rows["local"])).equals(
        sw.without_timing(sw.table(rows["dask"]))
    )
    point_s = {w: float(np.mean([r["time.wall_s"] for r in rows[w]])) for w in rows}
    outside = {w: walls[w] * WORKERS / n - point_s[w] for w in rows}
    overhead = outside["dask"] - outside["local"]
    print(
        json.dumps(
            {
                "bench": "sweep_dask",
                "points": n,
                "ok": {w: sum(r["status"] == "ok" for r in rows[w]) for w in rows},
                "order": args.order,
                "local_2_workers_s": round(walls["local"], 2),
                "dask_2_workers_s": round(walls["dask"], 2),
                "point_wall_s_mean": {w: round(v, 3) for w, v in point_s.items()},
                "outside_points_s_per_point": {w: round(v, 4) for w, v in outside.items()},
                "dask_overhead_per_point_s": round(overhead, 4),
                "wall_difference_per_point_s": round(
                    (walls["dask"] - walls["local"]) * WORKERS / n, 4
                ),
                "dask_overhead_share": round(overhead / point_s["local"], 4),
                "target_share": 0.05,
                "dask_table_equals_local": same,
                "when": time.strftime("%Y-%m-%dT%H:%MZ", time.gmtime()),
                "load": "2 cores shared with other agents: not a quiet machine",
            }
        )
    )


if __name__ == "__main__":
    main()
