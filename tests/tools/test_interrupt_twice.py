"""Two Ctrl-Cs to a real process busy in a long stage that reaches no safe point: the first
is only recorded (the stage goes on, "stopping"), the second stops the process at once with
exit status 130, as `cosim run` exits on KeyboardInterrupt."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# a stage that never calls interrupt.check(): only the second Ctrl-C can end it early; it
# reports the first request once, and would end on its own after 120 s ("stage done")
LONG_STAGE = """
import sys, time
from sim.core import interrupt
try:
    with interrupt.deferred():
        print("ready", flush=True)
        told = False
        end = time.monotonic() + 120
        while time.monotonic() < end:
            if interrupt.requested() and not told:
                print("stopping", flush=True)
                told = True
            time.sleep(0.002)
        print("stage done", flush=True)
except KeyboardInterrupt as exc:
    print(f"stopped: {type(exc).__name__}", flush=True)
    sys.exit(130)
"""


class Lines:
    """The child's stdout lines as they come, with a wait for a given one."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._changed = threading.Condition()
        threading.Thread(target=self._read, args=(stream,), daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self.lines.append("<eof>")
            self._changed.notify_all()

    def wait_for(self, line: str, timeout_s: float = 60.0) -> bool:
        with self._changed:
            return self._changed.wait_for(
                lambda: line in self.lines or "<eof>" in self.lines, timeout_s
            ) and (line in self.lines)


def test_second_ctrl_c_stops_a_long_stage_at_once_with_130() -> None:
    """First SIGINT: recorded, the process goes on; second: it exits 130 from inside the stage
    (a plain KeyboardInterrupt, not the safe point's Interrupted, and never 'stage done')."""
    proc = subprocess.Popen(
        [sys.executable, "-c", LONG_STAGE],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out = Lines(proc.stdout)
        assert out.wait_for("ready"), (out.lines, proc.stderr.read())
        proc.send_signal(signal.SIGINT)
        assert out.wait_for("stopping"), out.lines  # the handler recorded the first one
        assert proc.poll() is None  # and the stage goes on
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
        assert out.wait_for("stopped: KeyboardInterrupt"), out.lines
        assert out.lines == ["ready", "stopping", "stopped: KeyboardInterrupt", "<eof>"]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
