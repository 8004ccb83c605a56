"""The run never waits for a Rerun writer that does not read (bridge.rerun_process): what the
pipe cannot take goes to a backlog written as the child reads, in order, and the recording
is complete all the same."""

from __future__ import annotations

import os
import signal
import threading
from pathlib import Path

from bridge.rerun_process import RerunProcessSink
from tests.bridge.test_rerun_process_reference import at_run_priority, check_recording, probe_frames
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
