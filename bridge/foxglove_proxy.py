"""A WebSocket proxy in front of foxglove-sdk's server that accepts both subprotocols.

foxglove-sdk 0.30 accepts only `foxglove.sdk.v1`; clients that follow the published
ws-protocol spec (the official `@foxglove/ws-protocol` client, Lichtblick) offer
`foxglove.websocket.v1` and get HTTP 400. The messages are the same on both, so each client
connection is relayed message by message (text as text, binary as binary) to one upstream
connection that offers `foxglove.sdk.v1`; the client is answered with the subprotocol it
offered. The proxy runs its own asyncio loop in a daemon thread (the `websockets` package).

Why relayed and not rewritten: the proxy parses nothing of the protocol but one message, so
subscriptions, advertisements and the server's per-client backlog (a slow client loses its
oldest messages, the run is never held up) behave as without it. The one: foxglove-sdk can
advertise a channel to a client a moment before it accepts subscriptions to it (a client that
subscribes at once is answered "Unknown channel ID: N" about once in twenty, and its topic is
lost for the whole run). The proxy keeps each client's subscribe messages and, on that
answer, sends the subscription again a little later instead of passing the error on
(`RETRY_S`, at most `RETRIES` times; after that the error reaches the client).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
import threading
from collections.abc import Callable, Sequence
from http import HTTPStatus

from websockets.asyncio.client import ClientConnection, connect
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

#: what foxglove-sdk 0.30 speaks upstream
SDK_SUBPROTOCOL = "foxglove.sdk.v1"
#: the subprotocols clients may offer, preferred first
SUBPROTOCOLS = (SDK_SUBPROTOCOL, "foxglove.websocket.v1")
#: s the proxy waits at close for its connections to pass on the server's last messages
DRAIN_S = 5.0
#: a subscription the server did not know yet is sent again after RETRY_S, RETRIES times
RETRY_S = 0.05
RETRIES = 40
_UNKNOWN = re.compile(r"Unknown channel ID:? *(\d+)")


def _choose(connection: ServerConnection, offered: Sequence[str]) -> str | None:
    for name in SUBPROTOCOLS:
        if name in offered:
            return name
    return None


def _refuse_without_subprotocol(connection: ServerConnection, request: Request) -> Response | None:
    """HTTP 400 like foxglove-sdk for a client that offers neither subprotocol."""
    offered = request.headers.get_all("Sec-WebSocket-Protocol")
    names = {p.strip() for value in offered for p in value.split(",")}
    if names & set(SUBPROTOCOLS):
        return None
    return connection.respond(
        HTTPStatus.BAD_REQUEST,
        f"Missing expected sec-websocket-protocol header (one of {', '.join(SUBPROTOCOLS)})\n",
    )


class SubprotocolProxy:
    """Listens on `host:port` (0: a free port) and relays each client to `upstream_url`."""

    def __init__(self, upstream_url: str, host: str, port: int) -> None:
        self.upstream_url = upstream_url
        self._loop = asyncio.new_event_loop()
        self._handlers: set[asyncio.Task[None]] = set()
        self._server: Server | None = None
        started: asyncio.Future[int] = self._loop.create_future()
        self._thread = threading.Thread(
            target=self._run, args=(host, port, started), name="foxglove-proxy", daemon=True
        )
        self._thread.start()
        try:
            self.port = asyncio.run_coroutine_threadsafe(
                self._started(started), self._loop
            ).result()
        except OSError:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join()
            raise

    def _run(self, host: str, port: int, started: asyncio.Future[int]) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.create_task(self._serve(host, port, started))
        self._loop.run_forever()
        self._loop.close()

    @staticmethod
    async def _started(started: asyncio.Future[int]) -> int:
        return await started

    async def _serve(self, host: str, port: int, started: asyncio.Future[int]) -> None:
        try:
            self._server = await serve(
                self._relay,
                host,
                port,
                subprotocols=list(SUBPROTOCOLS),
                select_subprotocol=_choose,
                process_request=_refuse_without_subprotocol,
                compression=None,
                max_size=None,
                ping_timeout=60,
            )
        except OSError as exc:
            started.set_exception(exc)
            return
        started.set_result(int(self._server.sockets[0].getsockname()[1]))

    async def _relay(self, client: ServerConnection) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._handlers.add(task)
        try:
            async with connect(
                self.upstream_url,
                subprotocols=[SDK_SUBPROTOCOL],  # type: ignore[list-item]
                compression=None,
                max_size=None,
                ping_interval=None,  # loopback to a server that does not go quiet
            ) as upstream:
                subscriptions = _Subscriptions(upstream)
                pumps = [
                    asyncio.create_task(_pump(client, upstream, subscriptions.sent)),
                    asyncio.create_task(_pump(upstream, client, subscriptions.answered)),
                ]
                _, pending = await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
                for pump in pending:
                    pump.cancel()
        except (OSError, ConnectionClosed):
            return
        finally:
            self._handlers.discard(task)

    async def _close(self) -> None:
        if self._handlers:  # the upstream server has stopped: its last messages pass on
            await asyncio.wait(set(self._handlers), timeout=DRAIN_S)
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()

    def close(self) -> None:
        """Stop listening and close every connection (after the upstream server stopped, its
        last messages still reach the clients); idempotent."""
        if not self._thread.is_alive():
            return
        asyncio.run_coroutine_threadsafe(self._close(), self._loop).result()
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join()


Connection = ServerConnection | ClientConnection


class _Subscriptions:
    """One client's subscribe messages by channel id, to send again when the server answers
    that it does not know the channel yet (see the module's docstring)."""

    def __init__(self, upstream: Connection) -> None:
        self.upstream = upstream
        self.by_channel: dict[int, list[dict]] = {}
        self.retries: dict[int, int] = {}

    def sent(self, message: str | bytes) -> bool:
        """A client message on its way up: remember its subscriptions; always passed on."""
        if isinstance(message, str) and '"subscribe"' in message:
            try:
                msg = json.loads(message)
            except ValueError:
                return True
            if msg.get("op") == "subscribe":
                for sub in msg.get("subscriptions", []):
                    if isinstance(sub, dict) and isinstance(sub.get("channelId"), int):
                        self.by_channel.setdefault(sub["channelId"], []).append(sub)
        return True

    def answered(self, message: str | bytes) -> bool:
        """A server message on its way down: False (held back) for an "Unknown channel ID"
        status about a channel the client subscribed to, whose subscription is sent again."""
        if not isinstance(message, str) or "Unknown channel" not in message:
            return True
        try:
            status = json.loads(message).get("message", "")
        except ValueError:
            return True
        found = _UNKNOWN.search(str(status))
        if found is None:
            return True
        channel = int(found.group(1))
        subs = self.by_channel.get(channel)
        if not subs or self.retries.get(channel, 0) >= RETRIES:
            return True
        self.retries[channel] = self.retries.get(channel, 0) + 1
        again = json.dumps({"op": "subscribe", "subscriptions": subs})
        asyncio.get_running_loop().create_task(self._send_later(again))
        return False

    async def _send_later(self, message: str) -> None:
        await asyncio.sleep(RETRY_S)
        with contextlib.suppress(ConnectionClosed):
            await self.upstream.send(message)


async def _pump(
    source: Connection, sink: Connection, passes: Callable[[str | bytes], bool]
) -> None:
    """Every message from `source` to `sink` that `passes`, in order, until `source` closes."""
    try:
        async for message in source:
            if passes(message):
                await sink.send(message)
    except ConnectionClosed:
        return
