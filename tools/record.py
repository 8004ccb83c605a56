"""`cosim record`: record cosim frames from a Zenoh router into MCAP files until stopped,
one file per run (`bridge.zenoh_record`: `--out` itself while one run is seen, then
`<stem>-<run_id>.mcap` for each).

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
        recorder = ZenohRecorder(
            opened.session,
            out,
            keyexpr,
            on_run=lambda run_id, path: say(f"run {run_id}: recording into {path}"),
        )

        def ended(run_id: str) -> None:
            bag = recorder.bags.get(run_id)
            say(f"run {run_id} ended" + (f" ({bag.frames} frames recorded)" if bag else ""))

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
    errors = recorder.errors
    refused = f", {len(errors)} frames refused ({errors[0]})" if errors else ""
    if not recorder.bags:
        say(f"recorded no frames (no run seen) into {out}{refused}")
    for run_id, bag in recorder.bags.items():
        names = recorder.attachments_of(run_id)
        extra = f", with {', '.join(names)}" if names else ""
        say(f"recorded {bag.frames} frames of run {run_id} into {bag.path}{extra}")
    if refused and recorder.bags:
        say(refused[2:])
    return recorder
