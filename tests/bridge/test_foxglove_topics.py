"""Foxglove live without lost topics (issue 23): every topic a run writes is announced before
it starts, through the kind contract (`Kind.topics`, `tools.runner.run_topics`), and a client
speaking the spec's subprotocol `foxglove.websocket.v1` (the official `@foxglove/ws-protocol`
client, Lichtblick) gets every message of every topic, as many as the run's MCAP holds.

The client here is a real WebSocket client speaking Foxglove's ws-protocol (advertise,
subscribe one channel at a time like the official client, binary message data); the official
client itself is run by `python -m tools.foxglove_check` (npm is not available to CI)."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest
from mcap.reader import make_reader
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from bridge.foxglove_live import FoxgloveLiveSink, FoxgloveServerError
from bridge.zenoh_session import free_port
from sim.core.kind import Kind
from tests.conftest import every_scenario
from tools.runner import run_topics

ROOT = Path(__file__).resolve().parents[2]
SPEC = "foxglove.websocket.v1"
SDK = "foxglove.sdk.v1"
TINY = ["ga.population=12", "ga.generations=4", "refine.solutions=1", "verify.solutions=1"]


class SpecClient:
    """A ws-protocol client in a thread: subscribes to each channel as it is advertised and
    keeps (log_time, payload) per topic until the server closes the connection."""

    def __init__(self, url: str, subprotocol: str = SPEC, connect_s: float = 120) -> None:
        self.url, self.offered, self.connect_s = url, subprotocol, connect_s
        self.subprotocol: str | None = None
        self.channels: dict[str, dict] = {}  # topic -> the advertised channel
        self.messages: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
        self.statuses: list[str] = []
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._main, daemon=True)
        self.thread.start()

    def _connect(self):
        deadline = time.monotonic() + self.connect_s
        while True:
            try:
                return connect(self.url, subprotocols=[self.offered], max_size=None)
            except OSError:  # not listening yet
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def _main(self) -> None:
        try:
            with self._connect() as ws:
                self.subprotocol = ws.subprotocol
                topic_of: dict[int, str] = {}
                for raw in ws:
                    if isinstance(raw, bytes):
                        assert raw[0] == 0x01, raw[:1]  # message data
                        sub, log_time = struct.unpack_from("<IQ", raw, 1)
                        self.messages[topic_of[sub]].append((log_time, raw[13:]))
                        continue
                    msg = json.loads(raw)
                    if msg["op"] == "advertise":
                        for ch in msg["channels"]:
                            self.channels[ch["topic"]] = ch
                            topic_of[ch["id"]] = ch["topic"]
                            sub = {"id": ch["id"], "channelId": ch["id"]}
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": [sub]}))
                    elif msg["op"] == "status":
                        self.statuses.append(msg["message"])
        except ConnectionClosed:
            return
        except BaseException as exc:  # reported by the test
            self.error = exc

    def join(self, timeout: float = 120) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the server did not close the connection"
        assert self.error is None, self.error


def mcap_messages(path: Path) -> tuple[dict[str, str], dict[str, list[tuple[int, bytes]]]]:
    """topic -> schema name, topic -> (log time, bytes) in the file's order."""
    schemas, messages = {}, defaultdict(list)
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            schemas[channel.topic] = schema.name
            messages[channel.topic].append((message.log_time, bytes(message.data)))
    return schemas, messages


class _Plain(Kind):
    state_topic = "/plain/state"

    def simulate(self, solution, index, t0, emit=None, controller=None):
        raise NotImplementedError


class _Declared(_Plain):
    state_schema = "cosim.PlainState"


def test_the_default_topics_are_the_state_the_scene_and_the_log():
    scene = {"/scene": "foxglove.SceneUpdate", "/log": "foxglove.Log"}
    # without state_schema the state is not announced (a live viewer advertises it late)
    assert _Plain(None).topics() == scene
    assert _Declared(None).topics() == {"/plain/state": "cosim.PlainState"} | scene


@pytest.mark.parametrize("offered", [SPEC, SDK])
def test_both_subprotocols_are_accepted_and_answered_with_the_one_offered(offered: str):
    advertise = [("/views", "cosim.Views")]
    with (
        FoxgloveLiveSink(port=0, advertise=advertise) as sink,
        connect(sink.url, subprotocols=[offered], open_timeout=60) as ws,
    ):
        assert ws.subprotocol == offered
        info = json.loads(ws.recv(timeout=60))
        assert info["op"] == "serverInfo"
        advertised = json.loads(ws.recv(timeout=60))
        assert advertised["op"] == "advertise"
        assert [c["topic"] for c in advertised["channels"]] == ["/views"]


def test_a_client_offering_neither_subprotocol_is_refused_with_http_400():
    with FoxgloveLiveSink(port=0) as sink:
        with pytest.raises(InvalidStatus) as refused:
            connect(sink.url, subprotocols=["chat"], open_timeout=60)
        assert refused.value.response.status_code == 400
        with pytest.raises(InvalidStatus):
            connect(sink.url, open_timeout=60)  # no subprotocol at all


@pytest.mark.slow
def test_cosim_run_foxglove_delivers_every_topic_to_a_spec_client(tmp_path: Path) -> None:
    """The run waits for the client, which subscribes to what it was told of: every topic,
    the ones first written mid-run (`/optim/solutions`, `/scene`, `/log`) too, arrives whole."""
    port = free_port()
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tools.cli", "run", "scenarios/grasp_form_rectangle.yaml"]
        + ["--out", str(run_dir), "--no-rerun", "--foxglove", "--foxglove-port", str(port)]
        + ["--wait-subscribers", "120"]
        + [f"--set={s}" for s in TINY],
        cwd=ROOT,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    client = SpecClient(f"ws://127.0.0.1:{port}")
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    assert "foxglove: a client subscribed; starting" in err, err
    client.join()
    assert client.subprotocol == SPEC
    schemas, messages = mcap_messages(run_dir / "recording.mcap")
    assert {"/optim/solutions", "/scene", "/log", "/grasp/state"} <= set(messages)
    assert not [s for s in client.statuses if "nknown channel" in s], client.statuses
    for topic, expected in messages.items():
        assert client.channels[topic]["schemaName"] == schemas[topic], topic
        got = client.messages.get(topic, [])
        assert len(got) == len(expected), f"{topic}: {len(got)} of {len(expected)}"
        assert got == expected, topic  # the same bytes and log times, in order


@pytest.mark.slow
@pytest.mark.parametrize("path", every_scenario())
def test_every_topic_a_run_writes_was_announced_with_its_schema(path: Path, tiny_run) -> None:
    run = tiny_run(path)
    announced = run_topics(run.kind.config, run.kind)
    schemas, _ = mcap_messages(run.run_dir / "recording.mcap")
    missing = {t: s for t, s in schemas.items() if announced.get(t) != s}
    assert not missing, f"written but not announced (or with another schema): {missing}"


def test_a_port_in_use_is_a_clear_error_and_closing_leaves_no_thread():
    with (
        FoxgloveLiveSink(port=0) as first,
        pytest.raises(FoxgloveServerError, match="port in use"),
    ):
        FoxgloveLiveSink(port=first.port)
    assert not [t for t in threading.enumerate() if t.name == "foxglove-proxy"]
