"""The proxy hides foxglove-sdk's advertise/subscribe race: a subscription the server answers
with "Unknown channel ID: N" is sent again until the server takes it, and only a channel that
stays unknown reaches the client as an error. The upstream here is a scripted ws-protocol
server (websockets) that refuses a channel's first subscriptions, as the SDK does in the race."""

from __future__ import annotations

import asyncio
import json
import struct
import threading

import pytest
from websockets.asyncio.server import serve
from websockets.sync.client import connect

from bridge import foxglove_proxy
from bridge.foxglove_proxy import SDK_SUBPROTOCOL, SubprotocolProxy


class ScriptedServer:
    """Advertises channels 5 and 6; refuses the first `refusals` subscriptions of channel 6
    (and of 5 never); on an accepted subscription sends one message-data frame for it."""

    def __init__(self, refusals: int) -> None:
        self.refusals = refusals
        self.subscribes: list[int] = []
        self._loop = asyncio.new_event_loop()
        ready = threading.Event()
        self.port = 0

        async def handler(ws) -> None:
            ads = [
                {"id": c, "topic": f"/t{c}", "encoding": "json", "schemaName": "x"} for c in (5, 6)
            ]
            await ws.send(json.dumps({"op": "advertise", "channels": ads}))
            async for raw in ws:
                msg = json.loads(raw)
                for sub in msg["subscriptions"]:
                    channel = sub["channelId"]
                    self.subscribes.append(channel)
                    if channel == 6 and self.refusals > 0:
                        self.refusals -= 1
                        status = {
                            "op": "status",
                            "level": 2,
                            "message": f"Unknown channel ID: {channel}",
                        }
                        await ws.send(json.dumps(status))
                        continue
                    await ws.send(struct.pack("<BIQ", 1, sub["id"], 7) + b"{}")

        async def main() -> None:
            async with serve(handler, "127.0.0.1", 0, subprotocols=[SDK_SUBPROTOCOL]) as server:
                self.port = server.sockets[0].getsockname()[1]
                ready.set()
                await asyncio.Future()

        self._thread = threading.Thread(
            target=self._loop.run_until_complete, args=(main(),), daemon=True
        )
        self._thread.start()
        ready.wait(30)


def _client(proxy: SubprotocolProxy, want: int) -> tuple[list[int], list[str]]:
    """Subscribes to every advertised channel; returns (subscription ids with data, statuses)
    once `want` data frames or statuses came."""
    data, statuses = [], []
    with connect(f"ws://127.0.0.1:{proxy.port}", subprotocols=["foxglove.websocket.v1"]) as ws:
        for raw in ws:
            if isinstance(raw, bytes):
                data.append(struct.unpack_from("<I", raw, 1)[0])
            else:
                msg = json.loads(raw)
                if msg["op"] == "advertise":
                    subs = [{"id": c["id"], "channelId": c["id"]} for c in msg["channels"]]
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif msg["op"] == "status":
                    statuses.append(msg["message"])
            if len(data) + len(statuses) >= want:
                return sorted(data), statuses
    return sorted(data), statuses


def test_a_subscription_refused_in_the_race_is_sent_again_and_the_client_sees_no_error() -> None:
    server = ScriptedServer(refusals=3)
    proxy = SubprotocolProxy(f"ws://127.0.0.1:{server.port}", "127.0.0.1", 0)
    try:
        data, statuses = _client(proxy, want=2)
    finally:
        proxy.close()
    assert data == [5, 6] and statuses == []
    assert server.subscribes.count(6) == 4  # refused three times, taken the fourth


def test_a_channel_that_stays_unknown_reaches_the_client_as_the_servers_error(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setattr(foxglove_proxy, "RETRIES", 2)
    server = ScriptedServer(refusals=10**6)
    proxy = SubprotocolProxy(f"ws://127.0.0.1:{server.port}", "127.0.0.1", 0)
    try:
        data, statuses = _client(proxy, want=2)
    finally:
        proxy.close()
    assert data == [5] and statuses == ["Unknown channel ID: 6"]
    assert server.subscribes.count(6) == 3  # the client's, then RETRIES more
