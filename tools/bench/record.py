"""Benchmark of the "record" stage (issue 22): what a run waits for after its last frame is
the Rerun process (`bridge.rerun_process`) encoding the frames into recording.rrd at low
priority; the MCAP is closed in milliseconds. This measures that encoding in this process at
normal priority: the frames of a run's recording.mcap written through `RerunSink`.

    python -m tools.bench.record RUN_DIR [RUN_DIR ...]   # one JSON line per run

Figures: frames, the MCAP read, the Rerun import, the encoding (wall and CPU, median of 3)
and the share of it spent in cosim's own mapping (`bridge.rerun_map`) against Rerun's; and
the writer process as the record stage sees it: every frame already sent, the pipe closed,
how long until the .rrd is complete, with the writer's CPU share lowered throughout (as
before issue 22) and restored once its input ends (now), alternating, median of 3. On a
loaded machine the lowered writer waits behind every other job; idle, both are equal.
"""

from __future__ import annotations

import cProfile
import json
import pstats
import statistics
import sys
import time
from pathlib import Path


def _encode(frames, out: Path) -> None:
    from bridge.rerun_sink import RerunSink

    with RerunSink(out, recording_id="bench") as sink:
        for frame in frames:
            sink.write(frame)


_CHILD = """
import sys, time
import bridge.rerun_process as r
if sys.argv[1] == "lowered":
    r.restore_priority = lambda: False
r.lower_priority()
r.serve(sys.stdin.buffer, sys.argv[2], "bench")
"""


def _writer_tail(frames, out: Path, mode: str) -> float:
    """Wall time of a writer process handed every frame at once (pipe closed at the end)."""
    import io
    import os
    import pickle
    import subprocess

    from bridge.background import python
    from bridge.rerun_process import BATCH

    buf = io.BytesIO()
    for i in range(0, len(frames), BATCH):
        pickle.dump(frames[i : i + BATCH], buf, protocol=pickle.HIGHEST_PROTOCOL)
    cmd, env = python("bridge.rerun_process")
    t = time.perf_counter()
    subprocess.run(
        [cmd[0], "-c", _CHILD, mode, str(out)],
        input=buf.getvalue(),
        env=env | {"PYTHONPATH": env["PYTHONPATH"] + os.pathsep + os.getcwd()},
        check=True,
        start_new_session=True,  # a group of its own, as the run's writer
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - t


def bench(run_dir: Path, repeats: int = 3) -> dict:
    from bridge.mcap_read import read_frames

    t = time.perf_counter()
    import bridge.rerun_sink  # noqa: F401

    imported = time.perf_counter() - t
    t = time.perf_counter()
    frames = list(read_frames(run_dir / "recording.mcap"))
    read = time.perf_counter() - t
    out = Path("/dev/null") if Path("/dev/null").exists() else run_dir / "bench.rrd"
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        _encode(frames, out)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    prof = cProfile.Profile()
    prof.runcall(_encode, frames, out)
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in stats.values())
    mapping = sum(v[2] for k, v in stats.items() if k[0].endswith("rerun_map.py"))
    tails: dict[str, list[float]] = {"lowered": [], "restored": []}
    for _ in range(repeats):
        for mode in tails:
            tails[mode].append(_writer_tail(frames, out, mode))
    return {
        "writer_lowered_s": round(statistics.median(tails["lowered"]), 3),
        "writer_restored_s": round(statistics.median(tails["restored"]), 3),
        "run": run_dir.name,
        "frames": len(frames),
        "read_mcap_s": round(read, 3),
        "import_rerun_s": round(imported, 3),
        "encode_wall_s": round(statistics.median(wall), 3),
        "encode_cpu_s": round(statistics.median(cpu), 3),
        "rerun_map_share": round(mapping / total, 3) if total else None,
    }


def main(argv: list[str]) -> None:
    for arg in argv:
        print(json.dumps(bench(Path(arg))), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
