"""Zenoh → MCAP: a bag recorder for cosim frame streams.

Samples are written in the subscriber callback, straight into `McapSink`: a recorder that
cannot keep up pushes back on the router (publishers use BLOCK) instead of growing a queue.

Topics are rebuilt from keys (`cosim/<run_id>/grasp/state` → `/grasp/state`), so one MCAP
holds one run, and every run seen gets its own (as `cosim view --save` does with .rrd files):
with one run the file is `path` itself; when a second run appears, the first file is renamed
(while open: POSIX keeps writing to it) and every run gets `<stem>-<run_id>.mcap` next to
`path` (`on_run(run_id, path)` says so at once). Record `cosim/<run_id>/**` to keep one run.
Samples that are not cosim frames (no frame attachment: control replies, lock-step obs/act)
are counted in `skipped`. A run's MCAP is created at its first frame, with metadata `run_id`,
`source=zenoh` and the key expression; `close()` finishes them (an empty, valid file at
`path` if nothing arrived).

Run facts (`bridge.zenoh_wire`): the scenario and the kind's facts a run announces when it
starts become the bag's attachments, and the run's metadata (scenario, kind, seed, version)
joins the bag's `cosim` record, as in the run's own MCAP; `replay --verify` then works on the
bag. A recorder that joins after the start asks the run for them (`facts_key` queryable).
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from bridge import zenoh_wire
from bridge.mcap_sink import METADATA_NAME, McapSink
from bridge.sink import ClosesOnExit

DEFAULT_KEYEXPR = f"{zenoh_wire.PREFIX}/**"


@dataclass
class _Bag:
    """One run's MCAP and what is in it."""

    path: Path
    sink: McapSink
    frames: int = 0
    written: set[str] = field(default_factory=set)  # the run's facts already in the MCAP


class ZenohRecorder(ClosesOnExit):
    """Subscribes to `keyexpr` on `session` and records cosim frames, one MCAP per run."""

    def __init__(
        self,
        session: zenoh.Session,
        path: str | Path,
        keyexpr: str = DEFAULT_KEYEXPR,
        on_run: Callable[[str, Path], None] | None = None,
    ):
        self.path = Path(path)
        self.keyexpr = keyexpr
        self.session = session
        self.skipped = 0
        self.errors: list[str] = []
        self.bags: dict[str, _Bag] = {}  # run id -> its MCAP, in the order the runs came
        self._on_run = on_run
        self._lock = threading.Lock()
        self._closed = False
        self._facts: dict[str, dict[str, bytes]] = {}  # run id -> fact name -> bytes
        self._facts_subscriber = session.declare_subscriber(
            f"{zenoh_wire.RUN_FACTS}/**", self._on_fact
        )
        self._subscriber = session.declare_subscriber(keyexpr, self._on_sample)

    @property
    def run_id(self) -> str | None:
        """The first run recorded (None before any frame)."""
        return next(iter(self.bags), None)

    @property
    def frames(self) -> int:
        """Frames recorded, over every run."""
        return sum(b.frames for b in self.bags.values())

    @property
    def paths(self) -> dict[str, Path]:
        """Each run's MCAP file."""
        return {run_id: b.path for run_id, b in self.bags.items()}

    @property
    def attachments(self) -> list[str]:
        """Names of the first run's facts recorded as attachments so far."""
        return self.attachments_of(self.run_id or "")

    def attachments_of(self, run_id: str) -> list[str]:
        with self._lock:
            bag = self.bags.get(run_id)
            return sorted(bag.written - {zenoh_wire.METADATA_FACT}) if bag else []

    def _metadata(self, run_id: str) -> dict[str, str]:
        meta: dict[str, str] = {}
        raw = self._facts.get(run_id, {}).get(zenoh_wire.METADATA_FACT)
        if raw is not None:
            try:
                meta = {str(k): str(v) for k, v in json.loads(raw).items()}
            except (ValueError, AttributeError):
                self.errors.append(f"{run_id}: metadata.json is not a JSON object")
        return meta | {"run_id": run_id, "source": "zenoh", "keyexpr": self.keyexpr}

    def _per_run(self, run_id: str) -> Path:
        return self.path.with_name(f"{self.path.stem}-{run_id}{self.path.suffix or '.mcap'}")

    def _file_for(self, run_id: str) -> Path:
        """`path` for the first run; a second run renames the first one's file (lock held)."""
        if not self.bags:
            return self.path
        if len(self.bags) == 1:
            ((first, bag),) = self.bags.items()
            renamed = self._per_run(first)
            try:
                os.replace(bag.path, renamed)
                bag.path = renamed
                if self._on_run is not None:
                    self._on_run(first, renamed)
            except OSError as exc:  # e.g. a platform that cannot rename open files
                self.errors.append(f"{first}: could not rename {bag.path}: {exc}")
        return self._per_run(run_id)

    def _open_bag(self, run_id: str) -> _Bag:
        facts = self._facts.get(run_id, {})
        attachments = {k: v for k, v in facts.items() if k != zenoh_wire.METADATA_FACT}
        path = self._file_for(run_id)
        sink = McapSink(path, metadata=self._metadata(run_id), attachments=attachments)
        bag = _Bag(path, sink, written=set(facts))
        self.bags[run_id] = bag
        if self._on_run is not None:
            self._on_run(run_id, path)
        return bag

    def _write_facts(self, run_id: str, bag: _Bag) -> None:
        """Facts of a recorded run that arrived after its MCAP was opened (lock held)."""
        for name, data in self._facts.get(run_id, {}).items():
            if name in bag.written:
                continue
            if name == zenoh_wire.METADATA_FACT:
                bag.sink.add_metadata(METADATA_NAME, self._metadata(run_id))
            else:
                bag.sink.attach(name, data)
            bag.written.add(name)

    def _on_fact(self, sample: zenoh.Sample) -> None:
        # a Zenoh thread: never raise out of here
        found = zenoh_wire.split_facts_key(str(sample.key_expr))
        if found is None or sample.kind != zenoh.SampleKind.PUT:
            return
        run_id, name = found
        if name == zenoh_wire.TOPICS_FACT:  # for live viewers: not in the run's own MCAP
            return
        with self._lock:
            if self._closed:
                return
            self._facts.setdefault(run_id, {})[name] = sample.payload.to_bytes()
            bag = self.bags.get(run_id)
            if bag is not None:
                try:
                    self._write_facts(run_id, bag)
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
            try:
                bag = self.bags.get(run_id)
                if bag is None:
                    if zenoh_wire.METADATA_FACT not in self._facts.get(run_id, {}):
                        self._ask_for_facts(run_id)
                    bag = self._open_bag(run_id)
                bag.sink.write(frame)
                bag.frames += 1
            except Exception as exc:  # a frame MCAP refuses (schema change on a topic, …)
                self.errors.append(f"{frame.topic}: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        """Stop subscribing, then finish the MCAPs (summary and index)."""
        with contextlib.suppress(Exception):  # the session may already be closed
            self._subscriber.undeclare()
        with contextlib.suppress(Exception):
            self._facts_subscriber.undeclare()
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if not self.bags:  # nothing arrived: an empty, valid file
                McapSink(self.path, metadata=self._metadata("")).close()
            for bag in self.bags.values():
                bag.sink.close()
