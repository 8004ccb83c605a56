"""A Sink that streams every frame of a run live over Zenoh (wire format: `bridge.zenoh_wire`).

Why these choices:

- One publisher per topic, declared on first use with `CongestionControl.BLOCK`: Zenoh's
  default (DROP) silently loses messages under a burst, and a recorder must get every frame.
  BLOCK means the run waits for the network instead of queueing: memory stays bounded by
  Zenoh's fixed transmit queues, whatever a subscriber does. A subscriber that stalls
  completely is disconnected by the router after `congestion_control/block/wait_before_close`
  (5 s by default), so it slows a run down but cannot stop it.
- Publishing never fails the run: a Zenoh error (router gone, session closed) is counted and
  reported once on the `warn` callback. While the router is down puts find no route and are
  lost; the client reconnects by itself (≈1 s) and publishing resumes. The local MCAP is the
  record, the stream is a view.
- A liveliness token `cosim/@live/<run_id>` is declared while the sink is open, so clients see
  runs appear and end (also when the process dies: the router drops the token with its link).
"""

from __future__ import annotations

import contextlib
import json
import sys
from collections.abc import Callable

import zenoh

from bridge import codec, zenoh_wire
from bridge.sink import ClosesOnExit
from bridge.zenoh_session import zenoh_reason
from sim.core.frames import Frame


def _stderr(message: str) -> None:
    print(message, file=sys.stderr)


class ZenohSink(ClosesOnExit):
    """Publishes `codec.encode(frame)` to `cosim/<run_id>/<topic>` with the frame attachment.

    `session` is borrowed unless `owns_session` (then `close()` closes it too).
    """

    def __init__(
        self,
        session: zenoh.Session,
        run_id: str,
        *,
        owns_session: bool = False,
        liveliness: bool = True,
        warn: Callable[[str], None] = _stderr,
    ) -> None:
        self.session = session
        self.run_id = zenoh_wire.check_run_id(run_id)
        self._owns_session = owns_session
        self._warn = warn
        # per topic: its publisher, its schema and the attachment's schema part (encoded once)
        self._publishers: dict[str, tuple[zenoh.Publisher, str, bytes]] = {}
        self._token = (
            session.liveliness().declare_token(zenoh_wire.live_key(run_id)) if liveliness else None
        )
        self._closed = False
        self._facts: dict[str, bytes] = {}
        self._facts_queryable: zenoh.Queryable | None = None
        self.frames_published = 0
        self.errors = 0
        self.last_error: str | None = None

    def _publisher(self, frame: Frame) -> tuple[zenoh.Publisher, str, bytes]:
        found = self._publishers.get(frame.topic)
        if found is not None:
            if found[1] != frame.schema:
                raise ValueError(
                    f"topic {frame.topic} carries {found[1]}, got a frame of {frame.schema}"
                )
            return found
        publisher = self.session.declare_publisher(
            zenoh_wire.key_for(self.run_id, frame.topic),
            encoding=zenoh_wire.encoding_for(frame.schema),
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        found = (publisher, frame.schema, zenoh_wire.attachment_schema(frame.schema))
        self._publishers[frame.topic] = found
        return found

    def write(self, frame: Frame) -> None:
        if self._closed:
            raise ValueError(f"ZenohSink for run {self.run_id} is closed")
        payload = codec.encode(frame)  # a bad frame raises, like every other sink
        found = self._publishers.get(frame.topic)
        if found is None or found[1] != frame.schema:
            found = self._publisher(frame)
        publisher, _, schema = found
        try:
            publisher.put(payload, attachment=zenoh_wire.attachment_with(frame, schema))
        except Exception as exc:  # any Zenoh failure: counted, the run goes on
            self.errors += 1
            self.last_error = zenoh_reason(exc)
            if self.errors == 1:
                self._warn(
                    f"zenoh: publishing {frame.topic} failed ({self.last_error}); the run goes on"
                )
            return
        self.frames_published += 1

    def announce(self, metadata: dict[str, str], attachments: dict[str, bytes]) -> None:
        """Put the run's facts (its MCAP metadata and attachments, e.g. `scenario.yaml`) on
        `cosim/@run/<run_id>/<name>` and answer queries for them while the sink is open, so a
        recorder that joins late still gets them (see `bridge.zenoh_wire`)."""
        facts = dict(attachments)
        facts[zenoh_wire.METADATA_FACT] = json.dumps(metadata, sort_keys=True).encode()
        self._put_facts(facts)

    def announce_topics(self, topics: dict[str, str]) -> None:
        """Put every topic the run will write, with its schema, on
        `cosim/@run/<run_id>/topics.json` (served like the other facts), before its first
        frame: a live viewer (`cosim view --foxglove`) announces them all up front."""
        data = json.dumps(dict(topics), sort_keys=True).encode()
        self._put_facts({zenoh_wire.TOPICS_FACT: data})

    def _put_facts(self, facts: dict[str, bytes]) -> None:
        self._facts.update(facts)
        try:
            for name, data in facts.items():
                self.session.put(
                    zenoh_wire.facts_key(self.run_id, name),
                    data,
                    encoding=zenoh_wire.fact_encoding(name),
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
            if self._facts_queryable is None:
                self._facts_queryable = self.session.declare_queryable(
                    zenoh_wire.facts_key(self.run_id), self._answer_facts
                )
        except Exception as exc:  # like publishing: the stream is a view, the run goes on
            self.errors += 1
            self.last_error = zenoh_reason(exc)
            self._warn(f"zenoh: announcing run {self.run_id} failed ({self.last_error})")

    def _answer_facts(self, query: zenoh.Query) -> None:
        with contextlib.suppress(Exception):  # a Zenoh thread: never raise out of here
            for name, data in self._facts.items():
                key = zenoh_wire.facts_key(self.run_id, name)
                if zenoh.KeyExpr(key).intersects(query.key_expr):
                    query.reply(key, data, encoding=zenoh_wire.fact_encoding(name))

    def close(self) -> None:
        """Undeclare publishers and the liveliness token (and close an owned session)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._facts_queryable is not None:
                with contextlib.suppress(zenoh.ZError):
                    self._facts_queryable.undeclare()
            for publisher, _, _ in self._publishers.values():
                with contextlib.suppress(zenoh.ZError):  # the session may already be closed
                    publisher.undeclare()
            if self._token is not None:
                with contextlib.suppress(zenoh.ZError):
                    self._token.undeclare()
        finally:
            if self._owns_session and not self.session.is_closed():
                self.session.close()
