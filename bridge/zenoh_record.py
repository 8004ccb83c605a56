"""Zenoh → MCAP: a bag recorder for cosim frame streams.

Samples are written in the subscriber callback, straight into `McapSink`: a recorder that
cannot keep up pushes back on the router (publishers use BLOCK) instead of growing a queue.

Topics are rebuilt from keys (`cosim/<run_id>/grasp/state` → `/grasp/state`), so one MCAP
holds one run: the first run id seen is recorded, and frames of other runs are counted in
`other_runs` and skipped (record `cosim/<run_id>/**` to choose the run). Samples that are not
cosim frames (no frame attachment: control replies, lock-step obs/act) are counted in
`skipped`. The MCAP is created at the first frame, with metadata `run_id`, `source=zenoh` and
the key expression; `close()` finishes it (an empty, valid file if nothing arrived).

Run facts (`bridge.zenoh_wire`): the scenario and the kind's facts a run announces when it
starts become the bag's attachments, and the run's metadata (scenario, kind, seed, version)
joins the bag's `cosim` record, as in the run's own MCAP; `replay --verify` then works on the
bag. A recorder that joins after the start asks the run for them (`facts_key` queryable).
"""

from __future__ import annotations

import contextlib
import json
import threading
from pathlib import Path

import zenoh

from bridge import zenoh_wire
from bridge.mcap_sink import METADATA_NAME, McapSink
from bridge.sink import ClosesOnExit

DEFAULT_KEYEXPR = f"{zenoh_wire.PREFIX}/**"


class ZenohRecorder(ClosesOnExit):
    """Subscribes to `keyexpr` on `session` and records cosim frames to `path`."""

    def __init__(self, session: zenoh.Session, path: str | Path, keyexpr: str = DEFAULT_KEYEXPR):
        self.path = Path(path)
        self.keyexpr = keyexpr
        self.session = session
        self.run_id: str | None = None
        self.frames = 0
        self.skipped = 0
        self.other_runs = 0
        self.errors: list[str] = []
        self._sink: McapSink | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._facts: dict[str, dict[str, bytes]] = {}  # run id -> fact name -> bytes
        self._written: set[str] = set()  # facts of the recorded run already in the MCAP
        self._facts_subscriber = session.declare_subscriber(
            f"{zenoh_wire.RUN_FACTS}/**", self._on_fact
        )
        self._subscriber = session.declare_subscriber(keyexpr, self._on_sample)

    @property
    def attachments(self) -> list[str]:
        """Names of the run facts recorded as attachments so far."""
        with self._lock:
            return sorted(self._written - {zenoh_wire.METADATA_FACT})

    def _metadata(self, run_id: str) -> dict[str, str]:
        meta: dict[str, str] = {}
        raw = self._facts.get(run_id, {}).get(zenoh_wire.METADATA_FACT)
        if raw is not None:
            try:
                meta = {str(k): str(v) for k, v in json.loads(raw).items()}
            except (ValueError, AttributeError):
                self.errors.append(f"{run_id}: metadata.json is not a JSON object")
        return meta | {"run_id": run_id, "source": "zenoh", "keyexpr": self.keyexpr}

    def _open_sink(self, run_id: str) -> McapSink:
        facts = self._facts.get(run_id, {})
        attachments = {k: v for k, v in facts.items() if k != zenoh_wire.METADATA_FACT}
        self._written = set(facts)
        return McapSink(self.path, metadata=self._metadata(run_id), attachments=attachments)

    def _write_facts(self) -> None:
        """Facts of the recorded run that arrived after the MCAP was opened (lock held)."""
        assert self._sink is not None and self.run_id is not None
        for name, data in self._facts.get(self.run_id, {}).items():
            if name in self._written:
                continue
            if name == zenoh_wire.METADATA_FACT:
                self._sink.add_metadata(METADATA_NAME, self._metadata(self.run_id))
            else:
                self._sink.attach(name, data)
            self._written.add(name)

    def _on_fact(self, sample: zenoh.Sample) -> None:
        # a Zenoh thread: never raise out of here
        found = zenoh_wire.split_facts_key(str(sample.key_expr))
        if found is None or sample.kind != zenoh.SampleKind.PUT:
            return
        run_id, name = found
        with self._lock:
            if self._closed:
                return
            self._facts.setdefault(run_id, {})[name] = sample.payload.to_bytes()
            if self._sink is not None and run_id == self.run_id:
                try:
                    self._write_facts()
                except Exception as exc:
                    self.errors.append(f"{name}: {type(exc).__name__}: {exc}")

    def _ask_for_facts(self, run_id: str) -> None:
        """A recorder that joined after the run started asks the run for its facts (in a
        thread of its own: a query must not wait inside a subscriber callback)."""

        def ask() -> None:
            with contextlib.suppress(Exception):  # the run may have ended meanwhile
                for reply in self.session.get(zenoh_wire.facts_key(run_id), timeout=5.0):
                    if reply.ok is not None:
                        self._on_fact(reply.ok)

        threading.Thread(target=ask, name=f"facts-{run_id}", daemon=True).start()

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
                if zenoh_wire.METADATA_FACT not in self._facts.get(run_id, {}):
                    self._ask_for_facts(run_id)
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
        with contextlib.suppress(Exception):
            self._facts_subscriber.undeclare()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._sink is None:
                self._sink = self._open_sink(self.run_id or "")
            self._sink.close()
