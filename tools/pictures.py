"""The run folder's pictures drawn by a process of its own, beside the run.

Why: matplotlib's import and the drawing took a fifth of the rectangle's run (2-3.5 s of
its 10-17 s), all after the GA, on the run's one core while the other was idle. The child
starts with the run at lowered priority and imports matplotlib while the GA runs; it draws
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
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bridge.background import last_words, lower_priority, restore_priority, start
from sim.core import interrupt
from sim.core.kind import Kind
from sim.core.problem import Objective

Progress = Callable[[str, int, int], None]


class PicturesBeside:
    """Starts the child at once; `early()` after the GA, `late()` at the end, `close()`."""

    def __init__(self, kind: str, run_dir: Path) -> None:
        self._proc, self._err = start("tools.pictures", kind, str(run_dir))
        self._broken = False

    def _send(self, message: tuple[Any, ...] | bytes) -> None:
        data = message if isinstance(message, bytes) else pickle.dumps(message, protocol=5)
        assert self._proc.stdin is not None
        try:
            self._proc.stdin.write(data)
            self._proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self._broken = True  # the child is gone: late() says why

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
            data = pickle.dumps(("late", kind, solutions, history), protocol=5)
        except Exception:  # the kind holds something unpicklable (a solver, a handle)
            return False
        progress("plots", 0, 1)
        self._send(data)
        self.wait()
        progress("plots", 1, 1)
        return True

    def wait(self) -> None:
        """Until the child has ended (its input closed); Ctrl-C is taken while waiting."""
        assert self._proc.stdin is not None
        if not self._proc.stdin.closed:
            try:
                self._proc.stdin.close()
            except (BrokenPipeError, OSError):
                self._broken = True
        while self._proc.poll() is None:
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
        if self._proc.stdin is not None and not self._proc.stdin.closed:
            with contextlib.suppress(BrokenPipeError, OSError):
                self._proc.stdin.close()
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


def serve(source: Any, kind_name: str, run_dir: Path) -> None:
    """Draw what the messages on `source` ask for, until it ends."""
    from sim.core import registry

    registry.kind_class(kind_name)  # its package imported now, not when the kind arrives
    _warm()
    from tools import plots

    while True:
        try:
            message = pickle.load(source)
        except EOFError:
            return
        # the GA has ended (the other core is free) or the run waits for these: from now on
        # the run's share of the CPUs (lowered, a loaded machine left this child none)
        restore_priority()
        if message[0] == "early":
            jobs = plots.early_pictures(run_dir, *message[1:])
        else:
            jobs = plots.late_pictures(run_dir, *message[1:])
        for job in jobs:
            job()


def main(argv: list[str]) -> None:  # pragma: no mutate block (the child's side)
    lower_priority()  # the GA comes first: matplotlib is imported in the time it leaves
    serve(sys.stdin.buffer, argv[1], Path(argv[2]))


if __name__ == "__main__":
    main(sys.argv)
