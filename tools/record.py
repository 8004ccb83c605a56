"""`cosim record`: record cosim frames from a Zenoh router into an MCAP file until stopped.

Ctrl-C and SIGTERM are the normal way to stop: both finish the MCAP (summary and index) and
exit 0, because the file is then complete. `--duration` stops by itself (for scripts). It
says when a run starts and ends (the run's liveliness token), so a user knows when to stop.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bridge import zenoh_wire
from bridge.zenoh_record import DEFAULT_KEYEXPR, ZenohRecorder
from bridge.zenoh_session import open_client


def record(
    connect: str,
    out: Path,
    keyexpr: str = DEFAULT_KEYEXPR,
    *,
    config_file: Path | None = None,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    say: Callable[[str], None] = lambda m: print(m, file=sys.stderr, flush=True),
) -> ZenohRecorder:
    """Record until `stop` is set, `duration_s` passes, SIGTERM or Ctrl-C; returns the recorder."""
    stop = stop or threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    opened = open_client(connect, config_file)
    try:
        recorder = ZenohRecorder(opened.session, out, keyexpr)

        def ended(run_id: str) -> None:
            mine = run_id == recorder.run_id
            say(f"run {run_id} ended" + (f" ({recorder.frames} frames recorded)" if mine else ""))

        watch = zenoh_wire.watch_runs(
            opened.session, lambda run_id: say(f"run {run_id} started"), ended
        )
        say(f"recording {keyexpr} from {connect} into {out} (Ctrl-C to stop)")
        deadline = None if duration_s is None else time.monotonic() + duration_s
        try:
            while not stop.wait(0.1):
                if deadline is not None and time.monotonic() >= deadline:
                    break
        except KeyboardInterrupt:
            pass
        finally:
            with contextlib.suppress(Exception):
                watch.undeclare()
            recorder.close()
    finally:
        opened.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    extra = ""
    if recorder.other_runs:
        extra += f", {recorder.other_runs} frames of other runs skipped"
    if recorder.errors:
        extra += f", {len(recorder.errors)} frames refused ({recorder.errors[0]})"
    if recorder.attachments:
        extra += f", with {', '.join(recorder.attachments)}"
    say(f"recorded {recorder.frames} frames of run {recorder.run_id or '-'} into {out}{extra}")
    return recorder
