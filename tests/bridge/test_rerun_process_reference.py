"""bridge.rerun_process against what was sent: the .rrd read back with `rerun.chunk.RrdReader`
holds every entity with one row per frame and the values sent (seeded random ones), whether
the frames came through the child process or straight into `serve`; the input's end finishes
the file; a child that dies is reported with the last line it wrote to stderr."""

from __future__ import annotations

import io
import os
import pickle
import queue
import signal
import threading
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from bridge import rerun_process
from bridge.rerun_process import BATCH, RerunProcessSink, serve
from sim.core.frames import Frame
from tests.conftest import wait_until

STEP_NS = 10_000_000


def probe_frames(n: int, seed: int) -> tuple[list[Frame], np.ndarray, np.ndarray]:
    """n state frames on /probe (leaves x and y/z) and a log line every 10th: the reference
    is the values themselves."""
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 3.0, n)
    z = rng.integers(-1000, 1000, n)
    frames: list[Frame] = []
    for i in range(n):
        data = {"x": float(x[i]), "y": {"z": int(z[i])}}
        frames.append(Frame("/probe", "cosim.Probe", i * STEP_NS, data))
        if i % 10 == 0:
            frames.append(
                Frame("/log", "foxglove.Log", i * STEP_NS, {"level": 2, "message": f"{i}"})
            )
    return frames, x, z


def timed_rows(path: Path) -> dict[str, list]:
    """entity path -> the (sim_time, value) rows on the sim_time timeline, in time order."""
    rows: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream():
        if "sim_time" not in chunk.timeline_names:
            continue
        batch = chunk.to_record_batch()
        times = batch.column("sim_time").cast(pa.int64()).to_pylist()  # ns
        value = [n for n in batch.schema.names if n not in ("rerun.controls.RowId", "sim_time")]
        values = batch.column(value[0]).to_pylist() if value else [None] * len(times)
        rows.setdefault(chunk.entity_path, []).extend(zip(times, values, strict=True))
    return {k: sorted(v, key=lambda r: r[0]) for k, v in rows.items()}


def check_recording(path: Path, n: int, x: np.ndarray, z: np.ndarray, rid: str) -> None:
    rows = timed_rows(path)
    assert set(rows) == {"/probe/x", "/probe/y/z", "/log"}
    times = [i * STEP_NS for i in range(n)]
    assert [t for t, _ in rows["/probe/x"]] == times
    assert [v[0] for _, v in rows["/probe/x"]] == x.tolist()  # float64 both ways: exact
    assert [v[0] for _, v in rows["/probe/y/z"]] == [float(v) for v in z]
    assert [t for t, _ in rows["/log"]] == times[::10]
    (recording,) = RrdReader(str(path)).recordings()
    assert recording.recording_id == rid


def at_run_priority(sink: RerunProcessSink) -> RerunProcessSink:
    """Undo the child's lowered priority once it has set it (process and autogroup): the
    writer is meant to yield to its run, not to the other jobs of a loaded test machine,
    where a niced child took 40 s instead of 2. Needs the right to raise priority (root);
    without it the test only waits longer."""
    pid = sink._proc.pid
    niced = min(19, os.getpriority(os.PRIO_PROCESS, 0) + 10)  # os.nice is relative to ours

    def lowered() -> bool:
        try:
            group = Path(f"/proc/{pid}/autogroup").read_text()
            return "nice 10" in group and os.getpriority(os.PRIO_PROCESS, pid) == niced
        except (OSError, ProcessLookupError):
            return True  # no autogroup here, or the child already ended

    assert wait_until(lowered)
    try:
        Path(f"/proc/{pid}/autogroup").write_text("0")
        os.setpriority(os.PRIO_PROCESS, pid, os.getpriority(os.PRIO_PROCESS, 0))
    except OSError:
        pass
    return sink


def pickled(batches: list[list[Frame]]) -> bytes:
    out = io.BytesIO()
    for batch in batches:
        pickle.dump(batch, out, protocol=pickle.HIGHEST_PROTOCOL)
    return out.getvalue()


def test_serve_writes_every_frame_of_every_batch(tmp_path: Path) -> None:
    """In process: batches of any size (one frame, empty, many) all land in the file."""
    frames, x, z = probe_frames(97, seed=3)
    batches = [frames[:1], [], frames[1:50], frames[50:]]
    serve(io.BytesIO(pickled(batches)), str(tmp_path / "s.rrd"), "serve-1")
    check_recording(tmp_path / "s.rrd", 97, x, z, "serve-1")


# the reader thread ends on the cut with an UnpicklingError (in the child: on its stderr)
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_serve_finishes_the_file_when_the_input_is_cut_mid_batch(tmp_path: Path) -> None:
    """A writer that died halfway through a batch: the complete batches are in a readable
    file, the cut one is not."""
    frames, x, z = probe_frames(60, seed=4)
    whole = pickled([frames[:33]])  # probe frames 0..29 and their 3 log lines
    cut = pickled([frames[33:]])
    serve(io.BytesIO(whole + cut[: len(cut) // 2]), str(tmp_path / "cut.rrd"), "cut")
    check_recording(tmp_path / "cut.rrd", 30, x[:30], z[:30], "cut")


def test_a_failing_writer_leaves_only_a_daemon_reader(tmp_path: Path) -> None:
    """serve() failing while its input is still open leaves its reader thread blocked on the
    input: it must be a daemon, or it would keep the process from ending."""
    read_end, write_end = os.pipe()
    with os.fdopen(read_end, "rb") as source, os.fdopen(write_end, "wb") as feed:
        pickle.dump([Frame("/log", "foxglove.Log", 0, None)], feed)  # type: ignore[arg-type]
        feed.flush()
        before = set(threading.enumerate())
        with pytest.raises(AttributeError, match="'NoneType' object has no attribute 'get'"):
            serve(source, str(tmp_path / "f.rrd"), "failing")
        readers = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        assert readers and all(t.daemon for t in readers)
    # the input's end (closing `feed`) lets the reader finish
    assert wait_until(lambda: not any(t.is_alive() for t in readers))


def test_read_all_hands_on_each_batch_then_the_end() -> None:
    """The reader puts every unpickled batch in order, then None (also after garbage)."""
    got: queue.SimpleQueue = queue.SimpleQueue()
    hurry = threading.Event()
    rerun_process._read_all(io.BytesIO(pickled([[1], [2, 3]])), got, hurry)
    assert [got.get_nowait() for _ in range(3)] == [[1], [2, 3], None]
    assert got.empty() and not hurry.is_set()
    broken: queue.SimpleQueue = queue.SimpleQueue()
    with pytest.raises(pickle.UnpicklingError):
        rerun_process._read_all(io.BytesIO(pickled([[1]]) + b"garbage"), broken, hurry)
    assert [broken.get_nowait() for _ in range(2)] == [[1], None]


def test_hurry_ends_the_input_at_once_and_sets_the_flag() -> None:
    """HURRY (an interrupted run) is no batch: the reader stops there, ahead of anything sent
    after it, and says so; the batches before it are still handed on."""
    got: queue.SimpleQueue = queue.SimpleQueue()
    hurry = threading.Event()
    stream = pickled([[1], [2]]) + pickle.dumps(rerun_process.HURRY) + pickled([[3]])
    rerun_process._read_all(io.BytesIO(stream), got, hurry)
    assert hurry.is_set()
    assert [got.get_nowait() for _ in range(3)] == [[1], [2], None] and got.empty()


def test_within_the_grace_time_after_hurry_every_batch_still_lands(tmp_path, monkeypatch) -> None:
    """HURRY with time to spare: the backlog before it is still encoded, in full."""
    monkeypatch.setattr(rerun_process, "HURRY_S", 600.0)
    frames, x, z = probe_frames(40, seed=13)
    stream = pickled([frames[:11], frames[11:30], frames[30:]]) + pickle.dumps(rerun_process.HURRY)
    serve(io.BytesIO(stream), str(tmp_path / "g.rrd"), "grace")
    check_recording(tmp_path / "g.rrd", 40, x, z, "grace")


def test_hurry_through_the_child_ends_it_with_a_readable_file(tmp_path: Path) -> None:
    """The run's side: hurry() sends HURRY and ends the input, the child exits 0 and close()
    finds a readable file holding at least the first batch; hurry() after that is a no-op."""
    frames, _, _ = probe_frames(3 * BATCH, seed=14)
    sink = at_run_priority(RerunProcessSink(tmp_path / "c.rrd", recording_id="hurried"))
    for frame in frames:
        sink.write(frame)
    sink.hurry()
    assert sink._proc.stdin.closed and sink._batch == []
    sink.close()
    assert sink._proc.returncode == 0 and not sink._broken
    rows = timed_rows(tmp_path / "c.rrd")
    assert len(rows["/probe/x"]) >= 10  # the first batch at least
    sink.hurry()  # closed already: nothing to send, nothing raised


def test_after_hurry_the_file_is_closed_once_the_grace_time_is_up(tmp_path, monkeypatch) -> None:
    """With no grace time left the writer keeps only the first batch (the views and outlines
    come first) and closes a readable file; without HURRY every batch lands."""
    monkeypatch.setattr(rerun_process, "HURRY_S", 0.0)
    frames, x, z = probe_frames(40, seed=12)
    first = frames[:11]  # probe frames 0..9 and the log line at 0
    stream = pickled([first, frames[11:], frames[11:]]) + pickle.dumps(rerun_process.HURRY)
    serve(io.BytesIO(stream), str(tmp_path / "h.rrd"), "hurry")
    check_recording(tmp_path / "h.rrd", 10, x[:10], z[:10], "hurry")


def test_the_child_writes_every_entity_and_row(tmp_path: Path) -> None:
    """Through the child process: more frames than two batches, so full batches and the last
    partial one all arrive; `close()` returns once the file is complete."""
    frames, x, z = probe_frames(2 * BATCH, seed=5)
    assert len(frames) > 2 * BATCH and len(frames) % BATCH
    sink = at_run_priority(RerunProcessSink(tmp_path / "c.rrd", recording_id="child-1"))
    for i, frame in enumerate(frames, 1):
        sink.write(frame)
        assert len(sink._batch) == i % BATCH  # one pipe write per full batch
    sink.close()
    assert sink._proc.returncode == 0
    check_recording(tmp_path / "c.rrd", 2 * BATCH, x, z, "child-1")


def test_end_of_input_finishes_the_file_before_close(tmp_path: Path) -> None:
    """end() sends the partial batch and closes the pipe: the child completes the file and
    exits on its own; close() afterwards only collects it."""
    frames, x, z = probe_frames(20, seed=6)
    sink = at_run_priority(RerunProcessSink(tmp_path / "e.rrd", recording_id="ended"))
    for frame in frames:
        sink.write(frame)
    sink.end()
    assert sink._batch == [] and sink._proc.stdin.closed
    assert wait_until(lambda: sink._proc.poll() is not None)
    assert sink._proc.returncode == 0
    check_recording(tmp_path / "e.rrd", 20, x, z, "ended")
    sink.close()
    sink.end()  # after close: nothing to do
    assert sink._log.closed


def test_a_child_that_fails_is_reported_with_its_last_stderr_line(tmp_path: Path) -> None:
    """A frame the writer cannot take ends the child with status 1; close() raises with the
    path and the exception line of its traceback (the last thing it wrote to stderr)."""
    frames, _, _ = probe_frames(5, seed=7)
    target = tmp_path / "bad.rrd"
    sink = at_run_priority(RerunProcessSink(target, recording_id="bad"))
    for frame in frames:
        sink.write(frame)
    sink.write(Frame("/log", "foxglove.Log", 0, None))  # type: ignore[arg-type]
    sink._send()
    sink._proc.stdin.flush()
    # the child fails while its input is still open (as mid-run): it must still end with the
    # exception as its last words, not abort at shutdown over its reader thread
    assert wait_until(lambda: sink._proc.poll() is not None)
    with pytest.raises(RuntimeError) as info:
        sink.close()
    assert str(info.value) == (
        f"the Rerun recording {target} failed: "
        "AttributeError: 'NoneType' object has no attribute 'get'"
    )
    assert sink._proc.returncode == 1
    sink.close()  # reported once


def test_a_killed_child_is_reported_with_its_exit_status(tmp_path: Path) -> None:
    """A child killed without a word: the writes that follow find the pipe broken, and close()
    names the signal's exit status."""
    frames, _, _ = probe_frames(3 * BATCH, seed=8)
    sink = RerunProcessSink(tmp_path / "k.rrd", recording_id="killed")
    sink._proc.kill()
    sink._proc.wait()
    for frame in frames:
        sink.write(frame)  # no exception here: the run goes on
    assert sink._broken
    with pytest.raises(RuntimeError, match=r"k\.rrd failed: exit status -9$"):
        sink.close()


@pytest.mark.slow
def test_a_second_ctrl_c_in_close_ends_interrupted_and_leaves_no_child(tmp_path: Path) -> None:
    """Ctrl-C while close() waits for a child that cannot finish (stopped here):
    KeyboardInterrupt at once, not TimeoutExpired, and the child is ended with the run, not
    left behind (the user asked twice to stop; the MCAP is the record)."""
    frames, _, _ = probe_frames(30, seed=9)
    sink = at_run_priority(RerunProcessSink(tmp_path / "i.rrd", recording_id="ctrl-c"))
    for frame in frames:
        sink.write(frame)
    os.kill(sink._proc.pid, signal.SIGSTOP)
    main = threading.main_thread().ident

    def ctrl_c_once_close_waits() -> None:
        assert wait_until(lambda: sink._proc.stdin.closed)  # end() is done: close() waits
        signal.pthread_kill(main, signal.SIGINT)

    sender = threading.Thread(target=ctrl_c_once_close_waits, daemon=True)
    sender.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            sink.close()
    finally:
        sender.join(60)
        if sink._proc.poll() is None:  # the bug: a stopped child left behind
            os.kill(sink._proc.pid, signal.SIGCONT)
    assert sink._proc.returncode == -signal.SIGKILL


def test_a_child_that_stops_reading_early_is_no_complete_recording(tmp_path: Path) -> None:
    """Input it cannot unpickle ends the child's reading: it closes the file and exits 0, but
    the frames sent after that never arrive, so close() reports the broken pipe with the
    child's last stderr line instead of taking the file for complete."""
    frames, _, _ = probe_frames(3 * BATCH, seed=10)
    sink = at_run_priority(RerunProcessSink(tmp_path / "g.rrd", recording_id="garbled"))
    sink._proc.stdin.write(b"\xff is no pickle opcode")
    sink._proc.stdin.flush()
    assert wait_until(lambda: sink._proc.poll() is not None)
    assert sink._proc.returncode == 0
    for frame in frames:
        sink.write(frame)
    assert sink._broken
    with pytest.raises(RuntimeError, match=r"g\.rrd failed: _pickle\.UnpicklingError: "):
        sink.close()
