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
- Channels are advertised when a topic's first frame arrives; `advertise` creates some up front
  so that a client can subscribe before the run starts (`wait_for_subscriber`). While a client
  watches, a new topic's first message waits up to `grace_s` for it to subscribe, so the
  client sees that topic from its first message (a run's topics are few: it costs a moment
  once per topic, and nothing when nobody watches).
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
from bridge.sink import ClosesOnExit
from sim.core.frames import Frame

DEFAULT_PORT = 8765
#: messages buffered per client before the oldest are dropped (a burst of a whole GA or a
#: swarm's first seconds of frames fits)
BACKLOG = 16384
#: s a new topic's first message waits for a watching client to subscribe to it
GRACE_S = 0.5
#: topics every run writes, whatever its kind (advertised before the run starts)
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

    def wait_for_topic(self, topic: str, timeout_s: float) -> bool:
        """Wait until a client subscribes to `topic`, at most `timeout_s`."""
        with self._changed:
            return self._changed.wait_for(lambda: self.topics.get(topic, 0) > 0, timeout_s)


class FoxgloveLiveSink(ClosesOnExit):
    """Serves every frame written to it on `ws://host:port` for the Foxglove app."""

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
                host=host,
                port=port,
                context=self._context,
                server_listener=self._subscriptions,
                message_backlog_size=backlog,
            )
        except Exception as exc:
            raise FoxgloveServerError(
                f"could not start the Foxglove WebSocket server on {host}:{port}: {exc} "
                "(port in use? try another --port)"
            ) from None
        self.host = host
        self.grace_s = grace_s
        self.port = int(self.server.port)
        self._channels: dict[str, tuple[foxglove.Channel, str]] = {}
        self._closed = False
        self.frames_written = 0
        for topic, schema in advertise:
            self._channel(topic, schema)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    @property
    def subscribed(self) -> bool:
        """Whether a client has subscribed to a channel (since the server started)."""
        return self._subscriptions.ever.is_set()

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Wait until a client subscribes to one of the channels; False after `timeout_s`."""
        return self._subscriptions.ever.wait(timeout_s)

    def _channel(self, topic: str, schema: str) -> foxglove.Channel:
        found = self._channels.get(topic)
        if found is not None:
            channel, known = found
            if known != schema:
                raise ValueError(f"topic {topic} carries {known}, got a frame of {schema}")
            return channel
        channel = foxglove.Channel(
            topic,
            schema=foxglove.Schema(
                name=schema, encoding="jsonschema", data=schemas.schema_bytes(schema)
            ),
            message_encoding="json",
            context=self._context,
        )
        self._channels[topic] = (channel, schema)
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
