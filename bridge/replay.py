"""Replaying a recording into other sinks, and comparing frame streams (for `--verify`)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from itertools import zip_longest
from pathlib import Path
from typing import Any

from bridge.mcap_read import read_frames
from bridge.rerun_sink import RerunSink
from sim.core.frames import Frame


def replay_to_rerun(
    mcap_path: str | Path, rrd_path: str | Path, recording_id: str, *, allow_truncated: bool = False
) -> int:
    """Rebuild the .rrd view from the MCAP record; returns the number of frames replayed."""
    with RerunSink(rrd_path, recording_id=recording_id) as sink:
        for frame in read_frames(mcap_path, allow_truncated=allow_truncated):
            sink.write(frame)
        return sink.frames_written


def _data_difference(a: Any, b: Any, path: str, rel_tol: float) -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b), key=str):
            if key not in a or key not in b:
                side = "first" if key not in a else "second"
                return f"{path}/{key}: missing in the {side}"
            found = _data_difference(a[key], b[key], f"{path}/{key}", rel_tol)
            if found:
                return found
        return None
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = _data_difference(x, y, f"{path}/{i}", rel_tol)
            if found:
                return found
        return None
    both_numbers = all(isinstance(v, int | float) and not isinstance(v, bool) for v in (a, b))
    if both_numbers and rel_tol > 0 and math.isclose(a, b, rel_tol=rel_tol, abs_tol=0.0):
        return None
    if type(a) is not type(b) and not both_numbers:
        return f"{path}: {a!r} ({type(a).__name__}) != {b!r} ({type(b).__name__})"
    return None if a == b else f"{path}: {a!r} != {b!r}"


def frames_equal(
    a: Iterable[Frame], b: Iterable[Frame], *, rel_tol: float = 0.0, per_topic: bool = False
) -> str | None:
    """None when both streams hold the same frames in the same order, else the first difference.

    Compares topic, schema, log_time_ns and data (exactly, or numbers within `rel_tol`); the
    description names the frame index, topic and the data path that differs. `per_topic`:
    the same frames in the same order on each topic (a bag recorded over Zenoh interleaves
    topics as they arrived).
    """
    if per_topic:
        topics: dict[str, tuple[list[Frame], list[Frame]]] = {}
        for side, frames in enumerate((a, b)):
            for f in frames:
                topics.setdefault(f.topic, ([], []))[side].append(f)
        for topic in sorted(topics):
            found = frames_equal(*topics[topic], rel_tol=rel_tol)
            if found:
                return f"topic {topic}: {found}"
        return None
    missing = object()
    for i, (x, y) in enumerate(zip_longest(a, b, fillvalue=missing)):
        if x is missing or y is missing:
            side = "first" if x is missing else "second"
            return f"frame {i}: the {side} stream ended early"
        assert isinstance(x, Frame) and isinstance(y, Frame)
        for name in ("topic", "schema", "log_time_ns"):
            if getattr(x, name) != getattr(y, name):
                return f"frame {i} ({x.topic}): {name} {getattr(x, name)!r} != {getattr(y, name)!r}"
        found = _data_difference(x.data, y.data, "data", rel_tol)
        if found:
            return f"frame {i} ({x.topic} at {x.log_time_ns}): {found}"
    return None
