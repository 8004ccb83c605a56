"""A run's .rrd written by a process of its own: `RerunSink` on the other side of a pipe.

Rerun's import (about 0.5 s) and its encoding of every frame then cost the run no time on a
second core, and the recording is finished even if the run's process dies: the child closes
the .rrd when its input ends, whatever ended it. The child runs in its own session, so a
Ctrl-C at the terminal reaches only the run, which closes this sink like any other.

    python -m bridge.rerun_process OUT.rrd RECORDING_ID   # reads pickled frame batches
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pickle
import queue
import select
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import BinaryIO

from bridge.background import last_words, lower_priority, restore_priority, start
from bridge.sink import ClosesOnExit
from sim.core.frames import Frame

BATCH = 64  # frames per pickle: one write per batch, not per frame
HURRY = "hurry"  # in place of a batch: finish the file soon, drop what is not encoded by then
HURRY_S = 2.0  # s the child goes on encoding after HURRY before it closes the file
PIPE_BYTES = 16 << 20  # the pipe to the child: a run's frames, so a starved child never blocks it


def _widen(pipe: BinaryIO) -> int:
    """Make the pipe hold up to PIPE_BYTES (the default 64 kB filled while the child, at low
    priority on a loaded machine, got no CPU: the swarm's run then waited 11 s of its 54 s
    simulate stage in the pipe write); without the privilege to exceed the system's
    pipe-max-size, that size. Returns the size set (0: left as it was, e.g. not Linux)."""
    size_op = getattr(fcntl, "F_SETPIPE_SZ", None)
    if size_op is None:
        return 0
    sizes = [PIPE_BYTES]
    with contextlib.suppress(OSError, ValueError):
        sizes.append(int(Path("/proc/sys/fs/pipe-max-size").read_text()))
    for size in sizes:
        with contextlib.suppress(OSError):
            return fcntl.fcntl(pipe.fileno(), size_op, size)
    return 0


class RerunProcessSink(ClosesOnExit):
    """Sends frames in batches to `python -m bridge.rerun_process`; `close()` waits for the
    .rrd to be complete and raises with the child's last words if it failed."""

    def __init__(self, path: str | Path, *, recording_id: str) -> None:
        self.path = Path(path)
        self._proc, self._log = start("bridge.rerun_process", str(self.path), recording_id)
        assert self._proc.stdin is not None
        _widen(self._proc.stdin)
        self._fd = self._proc.stdin.fileno()
        os.set_blocking(self._fd, False)
        self._batch: list[Frame] = []
        self._broken = False
        self._closed = False
        # what the pipe cannot take now goes to a thread that writes it as the child reads:
        # the child runs at low priority and, on a loaded machine, may not read for seconds
        self._backlog: queue.SimpleQueue[bytes | None] | None = None
        self._writer: threading.Thread | None = None
        self._ended = False  # the backlog's end (None) is queued

    def write(self, frame: Frame) -> None:
        self._batch.append(frame)
        if len(self._batch) >= BATCH:
            self._send()

    def _send(self) -> None:
        batch, self._batch = self._batch, []
        if self._broken or not batch:
            return
        self._put(pickle.dumps(batch, protocol=pickle.HIGHEST_PROTOCOL))

    def _put(self, data: bytes) -> None:
        """Into the pipe at once as far as it takes it (and nothing waits before it), the
        rest behind the backlog, in order either way."""
        if self._backlog is None:
            try:
                n = os.write(self._fd, data)  # the pipe is non-blocking: never waits
            except BlockingIOError:
                n = 0
            except OSError:  # BrokenPipeError: the child is gone, close() says why
                self._broken = True
                return
            if n == len(data):
                return
            self._backlog = backlog = queue.SimpleQueue()
            rest = memoryview(data)[n:]  # begun: written whole even if hurried
            args = (rest, backlog)
            self._writer = threading.Thread(target=self._write_backlog, args=args, daemon=True)
            self._writer.start()
            return
        self._backlog.put(data)

    def _write_backlog(self, first: memoryview, backlog: queue.SimpleQueue) -> None:
        """The backlog into the pipe as the child reads it, then the pipe closed."""
        assert self._proc.stdin is not None
        data: bytes | memoryview | None = first
        while data is not None:
            view = memoryview(data)
            while len(view) and not self._broken:
                select.select([], [self._fd], [], 1.0)
                try:
                    view = view[os.write(self._fd, view) :]
                except BlockingIOError:
                    continue
                except OSError:
                    self._broken = True
            data = backlog.get()
        with contextlib.suppress(BrokenPipeError, OSError):
            self._proc.stdin.close()

    def end(self) -> None:
        """No more frames: the child finishes the .rrd while the run goes on (`close()`
        waits for it). With a backlog, its thread closes the pipe after the last of it."""
        if self._proc.stdin is None or self._proc.stdin.closed:
            return
        if self._backlog is not None:
            if not self._ended:
                self._send()
                self._backlog.put(None)
            self._ended = True
            return
        self._send()
        try:
            self._proc.stdin.close()
        except (BrokenPipeError, OSError):
            self._broken = True

    def hurry(self) -> None:
        """The run was interrupted: the child closes the .rrd with the frames it has encoded
        and drops the rest (a HURRY message ends the input), instead of encoding a backlog at
        low priority while the user waits. The MCAP is the record; the .rrd stays a readable
        view of what was encoded."""
        if self._proc.stdin is None or self._proc.stdin.closed:
            return
        self._batch = []
        if self._backlog is not None:  # what the child has not begun to get is dropped too
            with contextlib.suppress(queue.Empty):
                while True:
                    self._backlog.get_nowait()
            self._ended = False  # the end of input was dropped with it: sent again below
        if not self._broken:
            self._put(pickle.dumps(HURRY, protocol=pickle.HIGHEST_PROTOCOL))
        self.end()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self.end()
            try:
                if self._writer is not None:
                    self._writer.join()  # the backlog into the pipe, then the pipe closed
                code = self._proc.wait()
            except KeyboardInterrupt:  # Ctrl-C while waiting: stop now, leave nothing behind
                self._proc.kill()
                self._proc.wait()
                raise
            if code != 0 or self._broken:
                why = last_words(self._log, code)
                raise RuntimeError(f"the Rerun recording {self.path} failed: {why}")
        finally:
            self._log.close()


def _read_all(source: BinaryIO, batches: queue.SimpleQueue, hurry: threading.Event) -> None:
    """Unpickle batches as they come, then None: the run never waits on a full pipe while
    this process imports Rerun or encodes. HURRY sets `hurry` at once, ahead of the backlog."""
    try:
        while (batch := pickle.load(source)) != HURRY:
            batches.put(batch)
        hurry.set()
    except EOFError:
        # the run closed the pipe (it now waits for this file: the "record" stage), or died:
        # finish the file either way, no longer yielding the CPU to a run that only waits
        restore_priority()
    finally:
        batches.put(None)


def serve(source: BinaryIO, path: str, recording_id: str) -> None:
    """Writes every frame batch from `source` into `path` until it ends (cleanly or not)."""
    # frames may hold numpy values, so unpickling imports numpy: import it here first, as an
    # import of numpy by two threads at once fails (the reader's and Rerun's below)
    import numpy  # noqa: F401

    batches: queue.SimpleQueue = queue.SimpleQueue()
    hurry = threading.Event()  # the run was interrupted: finish with what is encoded
    threading.Thread(target=_read_all, args=(source, batches, hurry), daemon=True).start()
    from bridge.rerun_sink import RerunSink  # 0.5 s, while the reader takes the first frames

    with RerunSink(path, recording_id=recording_id) as sink:
        deadline = None  # set when HURRY is seen: encode for HURRY_S more, then close
        written = 0  # the first batch (the views, the scene's outlines) is always written
        while (batch := batches.get()) is not None:
            if hurry.is_set() and written:
                deadline = deadline or time.monotonic() + HURRY_S
                if time.monotonic() >= deadline:
                    break
            for frame in batch:
                sink.write(frame)
            written += 1


# runs only in the child, where mutmut's record of which test reaches what cannot see it; the
# child tests of tests/bridge/test_rerun_process_reference.py cover it (last words, status 1)
def main(argv: list[str]) -> None:  # pragma: no mutate block
    """Serve stdin; a failure is reported on stderr and ends the process at once with status
    1. Not by unwinding: the reader thread is still blocked in stdin's read, holding its lock,
    and an interpreter that shuts down around it aborts (SIGABRT) with "Fatal Python error:
    ... could not acquire lock for <stdin>" as its last words instead of the exception's."""
    lower_priority()  # the run's own process comes first
    try:
        serve(sys.stdin.buffer, argv[1], argv[2])
    except BaseException:
        traceback.print_exc()
        sys.stderr.flush()
        os._exit(1)


if __name__ == "__main__":
    main(sys.argv)
