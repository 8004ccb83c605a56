"""The run folder's pictures drawn by a process of its own, beside the run.

Why: matplotlib's import and the drawing took a fifth of the rectangle's run (2-3.5 s of
its 10-17 s), all after the GA, on the run's one core while the other was idle. The child
starts with the run at lowered priority (the GA and the yardstick have both cores: at the
run's priority its import slowed the GA) and imports matplotlib in what time they leave; the
GA's end restores its priority (a loaded machine gives a lowered child none); it draws
the convergence picture as soon as the GA has ended (while the run refines and simulates),
and the front and the kind's own pictures (`Kind.figures`, on an unpickled copy of the kind
taken after its simulations) once the run sends them. A kind that does not pickle is drawn
in the run's process as before (`tools.plots.write_all`). The child runs in its own session,
so a Ctrl-C at the terminal reaches only the run, which stops it.

    python -m tools.pictures KIND RUN_DIR   # reads pickled messages on stdin
"""

from __future__ import annotations

import contextlib
import pickle
import queue
import struct
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, BinaryIO

from bridge.background import last_words, lower_priority, restore_priority, start
from sim.core import interrupt
from sim.core.kind import Kind
from sim.core.problem import Objective

Progress = Callable[[str, int, int], None]
_LENGTH = struct.Struct("<Q")


class PicturesBeside:
    """Starts the child at once; `early()` after the GA, `late()` at the end, `close()`."""

    def __init__(self, kind: str, run_dir: Path) -> None:
        self._proc, self._err = start("tools.pictures", kind, str(run_dir))
        self._broken = False
        # writes go through a thread: the child reads only once matplotlib is imported (at
        # low priority, seconds on a loaded machine), and a message larger than the pipe
        # must not hold the run up until then
        self._queue: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._writer = threading.Thread(target=self._write_all, daemon=True)
        self._writer.start()

    def _write_all(self) -> None:
        stdin = self._proc.stdin
        assert stdin is not None
        while (data := self._queue.get()) is not None:
            try:
                stdin.write(data)
                stdin.flush()
            except (BrokenPipeError, OSError, ValueError):
                self._broken = True  # the child is gone (or was stopped): wait() says why
                break
        with contextlib.suppress(BrokenPipeError, OSError):
            stdin.close()

    def _send(self, message: tuple[Any, ...] | bytes) -> None:
        self._queue.put(message if isinstance(message, bytes) else packed(message))

    def early(self, objectives: Sequence[Objective], history: list[dict[str, Any]]) -> None:
        """The GA has ended: the convergence picture can be drawn."""
        self._send(("early", list(objectives), history))

    def late(
        self,
        kind: Kind,
        solutions: list[dict[str, Any]],
        history: list[dict[str, Any]],
        progress: Progress,
    ) -> bool:
        """Hand over the rest and wait until every picture is written; False (nothing sent)
        when the kind does not pickle: the caller draws the late pictures itself."""
        try:
            data = packed(("late", kind, solutions, history))
        except Exception:  # the kind holds something unpicklable (a solver, a handle)
            return False
        progress("plots", 0, 1)
        self._send(data)
        self.wait()
        progress("plots", 1, 1)
        return True

    def wait(self) -> None:
        """Until the child has ended (its input closed); Ctrl-C is taken while waiting."""
        self._queue.put(None)  # the writer closes the child's input after the last message
        while self._writer.is_alive() or self._proc.poll() is None:
            interrupt.check("pictures")
            time.sleep(0.01)
        code = self._proc.returncode
        if code != 0 or self._broken:
            raise RuntimeError(f"the pictures' process failed: {last_words(self._err, code)}")

    def close(self) -> None:
        """Stop the child if it still runs (an interrupted or failed run)."""
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        self._queue.put(None)
        self._writer.join(5)  # the pipe is broken now: the writer ends at once
        self._err.close()


def _warm() -> None:
    """matplotlib and its fonts loaded before the run needs them (a first text costs 0.2 s)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import tools.plots  # noqa: F401

    fig = plt.figure(figsize=(1, 1))
    fig.text(0.5, 0.5, "warm °", fontsize=8)
    fig.canvas.draw()
    plt.close(fig)


def packed(message: tuple[Any, ...]) -> bytes:
    """A message as the child reads it: its length (8 bytes, little-endian), then its pickle."""
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    return _LENGTH.pack(len(data)) + data


def _read_all(source: BinaryIO, messages: queue.SimpleQueue) -> None:
    """Raw messages as they come, then None: the run never waits on a full pipe while this
    process imports matplotlib. The first one means the GA has ended (the other core is
    free) or the run waits for the pictures: from then on the child has the run's share of
    the CPUs, even while it still imports."""
    restored = False
    try:
        while len(head := source.read(_LENGTH.size)) == _LENGTH.size:
            (size,) = _LENGTH.unpack(head)
            data = source.read(size)
            if len(data) < size:
                break  # cut short: the run died
            restored = restored or restore_priority() or True
            messages.put(data)
    finally:
        messages.put(None)


def serve(source: BinaryIO, kind_name: str, run_dir: Path) -> None:
    """Draw what the messages on `source` ask for, until it ends."""
    import numpy  # noqa: F401 (before the reader thread: two threads importing numpy fail)

    messages: queue.SimpleQueue = queue.SimpleQueue()
    threading.Thread(target=_read_all, args=(source, messages), daemon=True).start()
    from sim.core import registry

    registry.kind_class(kind_name)  # its package imported now, not when the kind arrives
    _warm()
    from tools import plots

    while (data := messages.get()) is not None:
        what, *args = pickle.loads(data)
        if what == "early":
            jobs = plots.early_pictures(run_dir, *args)
        else:
            jobs = plots.late_pictures(run_dir, *args)
        for job in jobs:
            job()


def main(argv: list[str]) -> None:  # pragma: no mutate block (the child's side)
    lower_priority()  # the GA and the yardstick have both cores; the import waits for one
    serve(sys.stdin.buffer, argv[1], Path(argv[2]))


if __name__ == "__main__":
    main(sys.argv)
