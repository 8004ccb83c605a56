"""Live viewing in the Foxglove app: foxglove-sdk's WebSocket server, checked with a real
WebSocket client speaking Foxglove's ws-protocol (advertise, subscribe, binary message data):
the channels are the MCAP's (topic, JSON encoding, schema name and JSON Schema) and the
messages carry the MCAP's bytes and log times, from a sink, from `cosim run --foxglove` and
from `cosim view --foxglove` (Zenoh to Foxglove)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest
import websockets
from mcap.reader import make_reader

from bridge.foxglove_live import FoxgloveLiveSink
from bridge.mcap_read import read_frames
from bridge.zenoh_session import free_port, open_client, open_router
from bridge.zenoh_sink import ZenohSink
from tests.conftest import wait_routed
from tools import synthetic
from tools.runner import RunOptions, run_scenario

ROOT = Path(__file__).resolve().parents[2]
COSIM = [sys.executable, "-m", "tools.cli"]
TINY = ["ga.population=12", "ga.generations=5", "refine.solutions=1", "verify.solutions=1"]


class Client:
    """A Foxglove ws-protocol client in a thread: subscribes to every channel as it is
    advertised and keeps (log_time, payload) per topic until the server goes away or `stop`."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.channels: dict[int, dict] = {}
        self.messages: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
        self.subscribed = threading.Event()
        self.statuses: list[str] = []  # the server's "Unknown channel" answers, for the record
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=lambda: asyncio.run(self._main()), daemon=True)
        self.thread.start()

    async def _connect(self):
        deadline = time.monotonic() + 60
        while True:
            try:
                return await websockets.connect(self.url, subprotocols=["foxglove.sdk.v1"])
            except OSError:
                if time.monotonic() > deadline:
                    raise
                await asyncio.sleep(0.1)

    async def _main(self) -> None:
        try:
            ws = await self._connect()
            by_sub: dict[int, str] = {}
            resubscribed = 0
            async with ws:
                while not self.stop.is_set():
                    try:
                        raw = await asyncio.wait_for(ws.recv(), 0.2)
                    except TimeoutError:
                        continue
                    except websockets.ConnectionClosed:
                        return
                    if isinstance(raw, bytes):
                        assert raw[0] == 0x01, raw[:1]  # message data
                        sub, log_time = struct.unpack_from("<IQ", raw, 1)
                        self.messages[by_sub[sub]].append((log_time, raw[13:]))
                        continue
                    msg = json.loads(raw)
                    if msg["op"] == "advertise":
                        subs = []
                        for ch in msg["channels"]:
                            self.channels[ch["id"]] = ch
                            by_sub[ch["id"]] = ch["topic"]
                            subs.append({"id": ch["id"], "channelId": ch["id"]})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        self.subscribed.set()
                    elif msg["op"] == "status" and "nknown channel" in msg.get("message", ""):
                        # foxglove-sdk's race (issue 23): a subscribe right after a mid-run
                        # advertise can meet "Unknown channel ID"; a client subscribes again
                        self.statuses.append(msg["message"])
                        resubscribed += 1
                        subs = []
                        for cid, ch in self.channels.items():
                            sid = cid + 1000 * resubscribed
                            by_sub[sid] = ch["topic"]
                            subs.append({"id": sid, "channelId": cid})
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        except BaseException as exc:  # reported by the test
            self.error = exc

    def join(self, timeout: float = 60) -> None:
        self.thread.join(timeout)
        assert self.error is None, self.error


def mcap_channels_and_messages(path: Path):
    """(topic -> (encoding, schema name, schema encoding, schema bytes)), topic -> messages."""
    channels, messages = {}, defaultdict(list)
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            channels[channel.topic] = (
                channel.message_encoding,
                schema.name,
                schema.encoding,
                bytes(schema.data),
            )
            messages[channel.topic].append((message.log_time, bytes(message.data)))
    return channels, messages


def assert_same_channels(client: Client, mcap_channels: dict) -> None:
    served = {
        ch["topic"]: (ch["encoding"], ch["schemaName"], ch["schemaEncoding"], ch["schema"].encode())
        for ch in client.channels.values()
    }
    for topic, expected in mcap_channels.items():
        if topic in served:
            assert served[topic] == expected, topic


@pytest.mark.slow
def test_the_sink_serves_the_mcap_channels_and_bytes_to_a_websocket_client(
    tmp_path: Path,
) -> None:
    run = run_scenario(
        ROOT / "scenarios/grasp_form_rectangle.yaml",
        RunOptions(out=tmp_path / "run", overrides=TINY, rerun=False, plots=False),
    )
    mcap = run.run_dir / "recording.mcap"
    channels, messages = mcap_channels_and_messages(mcap)
    advertise = [(topic, info[1]) for topic, info in channels.items()]
    with FoxgloveLiveSink(port=0, advertise=advertise) as sink:
        client = Client(sink.url)
        assert client.subscribed.wait(60) and sink.wait_for_subscriber(60)
        time.sleep(0.3)  # the subscription is in place on the server
        for frame in read_frames(mcap):
            sink.write(frame)
        deadline = time.monotonic() + 60  # generous: a loaded machine
        total = sum(len(m) for m in messages.values())
        while time.monotonic() < deadline and sum(map(len, client.messages.values())) < total:
            time.sleep(0.05)
    client.join()
    assert set(ch["topic"] for ch in client.channels.values()) == set(channels)
    assert_same_channels(client, channels)
    assert dict(client.messages) == dict(messages)  # every message, in order, same bytes


@pytest.mark.slow
def test_cosim_run_foxglove_waits_for_the_app_and_serves_the_run(tmp_path: Path) -> None:
    port = free_port()
    run_dir = tmp_path / "run"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [*COSIM, "run", "scenarios/grasp_form_rectangle.yaml", "--out", str(run_dir)]
        + ["--no-rerun", "--foxglove", "--foxglove-port", str(port), "--wait-subscribers", "60"]
        + [f"--set={s}" for s in TINY],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    client = Client(f"ws://127.0.0.1:{port}")
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert f"foxglove: serving on ws://127.0.0.1:{port}" in err
    assert "foxglove: a client subscribed; starting" in err
    client.join()
    channels, messages = mcap_channels_and_messages(run_dir / "recording.mcap")
    assert_same_channels(client, channels)
    assert {ch["topic"] for ch in client.channels.values()} == set(messages)
    # the topics of every run are advertised before it starts: every message
    for topic in ("/views", "/optim/generation"):
        assert client.messages[topic] == messages[topic], topic
    # a new topic waits a moment (grace_s) for the client to subscribe; a client slower than
    # that (a loaded machine) misses the start of it, never a message in between
    for topic, got in client.messages.items():
        assert got == messages[topic][-len(got) :], topic


@pytest.mark.slow
def test_cosim_view_foxglove_bridges_zenoh_to_the_app(tmp_path: Path) -> None:
    router = open_router()
    publisher = open_client(router.endpoint)
    port = free_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [*COSIM, "view", "--connect", router.endpoint, "--foxglove", "--port", str(port)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = ""
        deadline = time.monotonic() + 60
        while "viewing" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
            assert line or proc.poll() is None, proc.stderr.read()
        assert f"Foxglove at ws://127.0.0.1:{port}" in line, line
        client = Client(f"ws://127.0.0.1:{port}")
        # the viewer's Zenoh subscription has reached the router
        assert wait_routed(publisher.session, "cosim/fox-run/grasp/state")
        # the app subscribes once the viewer has advertised the topic (at its first frame):
        # publish until a frame arrives, then 400 more, all of which must arrive in order
        frames = []
        deadline = time.monotonic() + 120
        with ZenohSink(publisher.session, "fox-run") as sink:
            while not client.messages["/grasp/state"] and time.monotonic() < deadline:
                frames.append(synthetic.state(len(frames)))
                sink.write(frames[-1])
                time.sleep(0.01)
            for _ in range(400):
                frames.append(synthetic.state(len(frames)))
                sink.write(frames[-1])
                time.sleep(0.002)
        deadline = time.monotonic() + 60  # generous: a loaded machine
        while time.monotonic() < deadline and len(client.messages["/grasp/state"]) < 300:
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        publisher.close()
        router.close()
    client.stop.set()
    client.join()
    assert "run fox-run started" in err and "viewed fox-run" in err, err
    (channel,) = [c for c in client.channels.values() if c["topic"] == "/grasp/state"]
    assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
    got = client.messages["/grasp/state"]
    from bridge import codec

    sent = [(f.log_time_ns, codec.encode(f)) for f in frames]
    seen = f"{len(got)} of {len(sent)} frames; server said {client.statuses}"
    assert len(got) >= 300 and got == sent[-len(got) :], seen  # the tail from the subscription
