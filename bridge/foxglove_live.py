"""A Sink that serves frames live to the Foxglove app (foxglove-sdk's WebSocket server).

The channels are the MCAP's: one per topic, JSON messages with the topic's JSON Schema
(`bridge.schemas`, schema encoding `jsonschema`), the same bytes as the MCAP message
(`bridge.codec`) and log times in nanoseconds as in the MCAP (simulated time, or the
generation for the optimisation topics). So a run watched live in Foxglove (Open connection →
Foxglove WebSocket → `ws://127.0.0.1:8765`) shows what its recording shows.

Why these choices:

- A `foxglove.Context` of its own per sink: channels of two sinks (a test, a run and a viewer
  in one process) never mix, and closing one sink closes only its channels.
- Loopback by default, like every other cosim server; the port is the Foxglove app's default.
- Both subprotocols: foxglove-sdk 0.30 accepts only `foxglove.sdk.v1`, so the port is a small
  proxy (`bridge.foxglove_proxy`) that also accepts the spec's `foxglove.websocket.v1` (the
  official `@foxglove/ws-protocol` client, Lichtblick) and relays to the SDK's server on a
  free loopback port.
- Every topic of a run is announced before the run starts (`advertise`: the run's and the
  kind's topics, `tools.runner.run_topics`): a channel foxglove-sdk creates while a client is
  connected can answer that client's subscribe with "Unknown channel ID" and never deliver
  (issue 23), channels created before it connects were always complete. A topic nobody
  announced still gets a channel at its first frame; while a client watches, that first
  message waits up to `grace_s` for it to subscribe (the fallback for plug-ins).
- `cosim view --foxglove` serves runs that appear while clients are connected: each run puts
  its topic list on Zenoh (`cosim/@run/<run_id>/topics.json`) before its first frame, and the
  viewer `advertise`s them all when it arrives, waiting (up to ADVERTISE_WAIT_S) for a
  watching client to subscribe before any frame of the run is sent.
- Live viewing drops nothing on the run's side: a slow client loses its oldest messages in
  the server's per-client backlog, the run is never held up by it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from typing import Any

import foxglove

from bridge import codec, schemas
from bridge.foxglove_proxy import SubprotocolProxy
from bridge.sink import ClosesOnExit
from sim.core.frames import Frame

DEFAULT_PORT = 8765
#: messages buffered per client before the oldest are dropped (a burst of a whole GA or a
#: swarm's first seconds of frames fits)
BACKLOG = 16384
#: s a new topic's first message waits for a watching client to subscribe to it
GRACE_S = 0.5
#: s announced topics wait, together, for a watching client to subscribe to them
ADVERTISE_WAIT_S = 5.0
#: s without a new subscription after which a client has subscribed to what it wants
SETTLE_S = 0.3
#: topics every run writes, whatever its kind (advertised by `cosim view` before any run)
RUN_TOPICS = (("/views", "cosim.Views"), ("/optim/generation", "cosim.Generation"))


class FoxgloveServerError(RuntimeError):
    """The WebSocket server could not start (port in use, bad host)."""


class _Subscriptions:
    """foxglove-sdk's server listener: which topics clients subscribe to (called on the
    server's thread)."""

    def __init__(self) -> None:
        self.active = 0
        self.topics: dict[str, int] = {}
        self.ever = threading.Event()
        self._changed = threading.Condition()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._changed:
            self.active += 1
            self.topics[channel.topic] = self.topics.get(channel.topic, 0) + 1
            self._changed.notify_all()
        self.ever.set()

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._changed:
            self.active = max(0, self.active - 1)
            self.topics[channel.topic] = max(0, self.topics.get(channel.topic, 0) - 1)

    def settle(self, quiet_s: float, at_most_s: float) -> None:
        """Wait until no subscription came for `quiet_s` (a client subscribing to each
        channel in turn has done so), at most `at_most_s`."""
        deadline = time.monotonic() + at_most_s
        with self._changed:
            while time.monotonic() < deadline:
                if not self._changed.wait(min(quiet_s, max(0.0, deadline - time.monotonic()))):
                    return

    def wait_for_topics(self, topics: list[str], timeout_s: float, quiet_s: float) -> bool:
        """Wait until a client subscribes to every one of `topics`, at most `timeout_s`; once
        it has subscribed to some, stop after `quiet_s` without another (it wants no more)."""
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while True:
                missing = [t for t in topics if self.topics.get(t, 0) == 0]
                remaining = deadline - time.monotonic()
                if not missing or remaining <= 0:
                    return not missing
                some = len(missing) < len(topics)
                woken = self._changed.wait(min(quiet_s, remaining) if some else remaining)
                if some and not woken:
                    return False

    def wait_for_topic(self, topic: str, timeout_s: float) -> bool:
        """Wait until a client subscribes to `topic`, at most `timeout_s`."""
        with self._changed:
            return self._changed.wait_for(lambda: self.topics.get(topic, 0) > 0, timeout_s)


class FoxgloveLiveSink(ClosesOnExit):
    """Serves every frame written to it on `ws://host:port` for the Foxglove app (either
    subprotocol); `advertise`: (topic, schema) pairs announced before any frame."""

    def __init__(
        self,
        port: int = DEFAULT_PORT,
        host: str = "127.0.0.1",
        *,
        name: str = "cosim",
        advertise: Iterable[tuple[str, str]] = (),
        backlog: int = BACKLOG,
        grace_s: float = GRACE_S,
    ) -> None:
        self._context = foxglove.Context()
        self._subscriptions = _Subscriptions()
        try:
            self.server = foxglove.start_server(
                name=name,
                host="127.0.0.1",  # behind the proxy: only it connects
                port=0,
                context=self._context,
                server_listener=self._subscriptions,
                message_backlog_size=backlog,
            )
        except Exception as exc:
            raise FoxgloveServerError(
                f"could not start the Foxglove WebSocket server: {exc}"
            ) from None
        try:
            self._proxy = SubprotocolProxy(f"ws://127.0.0.1:{self.server.port}", host, port)
        except OSError as exc:
            self.server.stop()
            raise FoxgloveServerError(
                f"could not start the Foxglove WebSocket server on {host}:{port}: {exc} "
                "(port in use? try another --port)"
            ) from None
        self.host = host
        self.grace_s = grace_s
        self.port = self._proxy.port
        self._channels: dict[str, tuple[foxglove.Channel, str]] = {}
        self._closed = False
        self.frames_written = 0
        for topic, schema in advertise:
            self._create(topic, schema)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def subscribed(self) -> bool:
        """Whether a client has subscribed to a channel (since the server started)."""
        return self._subscriptions.ever.is_set()

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Wait until a client subscribes to one of the channels, and to the others it wants
        (no subscription for SETTLE_S); False after `timeout_s` without one."""
        if not self._subscriptions.ever.wait(timeout_s):
            return False
        self._subscriptions.settle(SETTLE_S, at_most_s=5.0)
        return True

    def advertise(
        self, topics: Iterable[tuple[str, str]], wait_s: float = ADVERTISE_WAIT_S
    ) -> bool:
        """Announce (topic, schema) channels before their first frame (`cosim view`: when a
        run's topic list arrives); while a client watches, wait up to `wait_s` for it to
        subscribe to each new one, so the topic's first message is not sent before (a client
        that subscribes to some only, like the Foxglove app for its panels' topics, is
        waited for until it has gone SETTLE_S without subscribing more). True when every new
        topic was subscribed to, or no client watches."""
        new = [topic for topic, schema in topics if self._create(topic, schema)]
        if new and self._subscriptions.active:
            return self._subscriptions.wait_for_topics(new, wait_s, quiet_s=SETTLE_S)
        return True

    def announce_topics(self, topics: dict[str, str]) -> None:
        """The run's topics (`FanOut.announce_topics`): advertised as in `advertise`."""
        self.advertise(topics.items())

    def _create(self, topic: str, schema: str) -> bool:
        """Create the topic's channel; False when it exists (with the same schema)."""
        found = self._channels.get(topic)
        if found is not None:
            if found[1] != schema:
                raise ValueError(f"topic {topic} carries {found[1]}, got {schema}")
            return False
        self._channels[topic] = (
            foxglove.Channel(
                topic,
                schema=foxglove.Schema(
                    name=schema, encoding="jsonschema", data=schemas.schema_bytes(schema)
                ),
                message_encoding="json",
                context=self._context,
            ),
            schema,
        )
        return True

    def _channel(self, topic: str, schema: str) -> foxglove.Channel:
        found = self._channels.get(topic)
        if found is not None:
            channel, known = found
            if known != schema:
                raise ValueError(f"topic {topic} carries {known}, got a frame of {schema}")
            return channel
        self._create(topic, schema)
        channel = self._channels[topic][0]
        if self._subscriptions.active:  # someone watches: let them subscribe to the new topic
            self._subscriptions.wait_for_topic(topic, self.grace_s)
        return channel

    def write(self, frame: Frame) -> None:
        if self._closed:
            raise ValueError(f"FoxgloveLiveSink on {self.url} is closed")
        data = codec.encode(frame)  # a bad frame raises, like every other sink
        self._channel(frame.topic, frame.schema).log(data, log_time=frame.log_time_ns)
        self.frames_written += 1

    def flush(self) -> None:
        """Nothing is buffered here (the server sends as frames are logged)."""
        return None

    def close(self, linger_s: float = 0.2) -> None:
        """Stop the server after a moment for the last messages to go out; idempotent."""
        if self._closed:
            return
        self._closed = True
        time.sleep(linger_s if self.frames_written else 0.0)
        for channel, _ in self._channels.values():
            channel.close()
        self.server.stop()
        self._proxy.close()  # after the server: its last messages pass on first
