"""Zenoh → MCAP: a bag recorder for cosim frame streams.

Samples are written in the subscriber callback, straight into `McapSink`: a recorder that
cannot keep up pushes back on the router (publishers use BLOCK) instead of growing a queue.

Topics are rebuilt from keys (`cosim/<run_id>/grasp/state` → `/grasp/state`), so one MCAP
holds one run: the first run id seen is recorded, and frames of other runs are counted in
`other_runs` and skipped (record `cosim/<run_id>/**` to choose the run). Samples that are not
cosim frames (no frame attachment: control replies, lock-step obs/act) are counted in
`skipped`. The MCAP is created at the first frame, with metadata `run_id`, `source=zenoh` and
the key expression; `close()` finishes it (an empty, valid file if nothing arrived).
"""

from __future__ import annotations

import contextlib
import threading
from pathlib import Path
from types import TracebackType
from typing import Self

import zenoh

from bridge import zenoh_wire
from bridge.mcap_sink import McapSink

DEFAULT_KEYEXPR = f"{zenoh_wire.PREFIX}/**"


class ZenohRecorder:
    """Subscribes to `keyexpr` on `session` and records cosim frames to `path`."""

    def __init__(self, session: zenoh.Session, path: str | Path, keyexpr: str = DEFAULT_KEYEXPR):
        self.path = Path(path)
        self.keyexpr = keyexpr
        self.run_id: str | None = None
        self.frames = 0
        self.skipped = 0
        self.other_runs = 0
        self.errors: list[str] = []
        self._sink: McapSink | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._subscriber = session.declare_subscriber(keyexpr, self._on_sample)

    def _open_sink(self, run_id: str) -> McapSink:
        meta = {"run_id": run_id, "source": "zenoh", "keyexpr": self.keyexpr}
        return McapSink(self.path, metadata=meta)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # Runs on a Zenoh thread: never raise out of here (it would only be logged by Zenoh).
        found = zenoh_wire.frame_from_sample(sample)
        with self._lock:
            if self._closed:
                return
            if found is None:
                self.skipped += 1
                return
            run_id, frame = found
            if self.run_id is None:
                self.run_id = run_id
            elif run_id != self.run_id:
                self.other_runs += 1
                return
            try:
                if self._sink is None:
                    self._sink = self._open_sink(run_id)
                self._sink.write(frame)
                self.frames += 1
            except Exception as exc:  # a frame MCAP refuses (schema change on a topic, …)
                self.errors.append(f"{frame.topic}: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        """Stop subscribing, then finish the MCAP (summary and index)."""
        with contextlib.suppress(Exception):  # the session may already be closed
            self._subscriber.undeclare()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._sink is None:
                self._sink = self._open_sink(self.run_id or "")
            self._sink.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
