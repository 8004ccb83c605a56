"""The run never waits for a Rerun writer that does not read (bridge.rerun_process): what the
pipe cannot take goes to a backlog written as the child reads, in order, and the recording
is complete all the same."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

from bridge.rerun_process import RerunProcessSink
from tests.bridge.test_rerun_process_reference import (
    at_run_priority,
    check_recording,
    probe_frames,
    timed_rows,
)
from tests.conftest import wait_until


def test_writes_to_a_stopped_child_return_and_every_frame_lands(tmp_path: Path) -> None:
    frames, x, z = probe_frames(30_000, seed=21)  # pickled, several times the pipe's size
    sink = at_run_priority(RerunProcessSink(tmp_path / "b.rrd", recording_id="backlog"))
    os.kill(sink._proc.pid, signal.SIGSTOP)  # a child that gets no CPU: it reads nothing
    done = threading.Event()

    def write_all() -> None:
        for frame in frames:
            sink.write(frame)
        sink.end()
        done.set()

    writer = threading.Thread(target=write_all, daemon=True)
    writer.start()
    try:
        assert wait_until(done.is_set, 120), "a write waited for the stopped child"
        assert sink._backlog is not None  # the pipe filled: the rest waited in the backlog
    finally:
        os.kill(sink._proc.pid, signal.SIGCONT)
    writer.join(120)
    sink.close()
    assert sink._proc.returncode == 0 and not sink._broken
    check_recording(tmp_path / "b.rrd", 30_000, x, z, "backlog")


def test_hurry_drops_the_backlog_and_the_child_still_ends(tmp_path: Path) -> None:
    """Interrupted with a backlog: what the child has not begun to get is dropped, HURRY and
    the end of input still reach it, and close() returns with a readable file."""
    frames, _, _ = probe_frames(30_000, seed=22)
    sink = at_run_priority(RerunProcessSink(tmp_path / "h.rrd", recording_id="hurried"))
    os.kill(sink._proc.pid, signal.SIGSTOP)
    try:
        for frame in frames:
            sink.write(frame)
        assert sink._backlog is not None
        sink.hurry()
    finally:
        os.kill(sink._proc.pid, signal.SIGCONT)
    closed = threading.Event()

    def close() -> None:
        sink.close()
        closed.set()

    threading.Thread(target=close, daemon=True).start()
    assert wait_until(closed.is_set, 120), "the child never saw the end of its input"
    assert sink._proc.returncode == 0 and not sink._broken
    rows = timed_rows(tmp_path / "h.rrd")
    assert 10 <= len(rows["/probe/x"]) <= 30_000
