"""MCAP → Zenoh: republish a recording at its recorded rate.

Pacing, in file order: a `sim_time` frame waits for the simulated time elapsed since the
previous sim_time frame; a `generation` frame (whose log time is an index, not a time) waits a
fixed `generation_interval_s`. `speed` divides every wait (2.0 = twice as fast; `inf` = as
fast as the network takes it). Waits follow one monotonic schedule, so sleep jitter does not
accumulate into drift.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from bridge.mcap_read import read_frames
from bridge.sink import Sink
from sim.core.frames import Frame


def schedule(
    frames: Iterable[Frame], *, speed: float = 1.0, generation_interval_s: float = 0.02
) -> Iterable[tuple[float, Frame]]:
    """(seconds after start at which to publish, frame) for each frame."""
    if not speed > 0:
        raise ValueError(f"speed must be > 0, got {speed}")
    at = 0.0
    last_sim_ns: int | None = None
    first = True
    for frame in frames:
        if frame.timeline == "generation":
            step = 0.0 if first else generation_interval_s
        else:
            step = 0.0 if last_sim_ns is None else max(0, frame.log_time_ns - last_sim_ns) / 1e9
            last_sim_ns = frame.log_time_ns
        first = False
        at += 0.0 if math.isinf(speed) else step / speed
        yield at, frame


def replay(
    mcap_path: str | Path,
    sink: Sink,
    *,
    speed: float = 1.0,
    generation_interval_s: float = 0.02,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    allow_truncated: bool = False,
) -> int:
    """Write the recording's frames into `sink` on the recorded schedule; returns the count.
    `allow_truncated`: a recording whose writer did not finish gives what it holds."""
    start = clock()
    n = 0
    frames = read_frames(mcap_path, allow_truncated=allow_truncated)
    for at, frame in schedule(frames, speed=speed, generation_interval_s=generation_interval_s):
        wait = start + at - clock()
        if wait > 0:
            sleep(wait)
        sink.write(frame)
        n += 1
    return n
