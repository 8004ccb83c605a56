"""`cosim view --foxglove` without lost topics (issue 23): a run puts its topic list on Zenoh
(`cosim/@run/<run_id>/topics.json`) before its first frame, and the viewer announces every
topic to Foxglove when the list arrives, so a connected client subscribes to each before any
frame of the run. Real router on loopback, a real run, a client speaking the spec's
`foxglove.websocket.v1`; counts and bytes compared with the run's own MCAP."""

from __future__ import annotations

import json
import struct
import threading
from pathlib import Path

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from bridge import zenoh_wire
from bridge.foxglove_live import RUN_TOPICS, FoxgloveLiveSink
from bridge.zenoh_session import open_client
from bridge.zenoh_sink import ZenohSink
from tests.bridge.test_foxglove_topics import SPEC, mcap_messages
from tests.conftest import wait_routed, wait_until
from tools.runner import RunOptions, run_scenario, run_topics
from tools.viewer import ViewerStats, view

ROOT = Path(__file__).resolve().parents[2]
TINY = ["ga.population=12", "ga.generations=4", "refine.solutions=1", "verify.solutions=1"]


class OrderedClient:
    """A ws-protocol client that subscribes to each channel as it is advertised and keeps
    every event in arrival order: ("advertise", topic) and ("message", topic, log time, bytes)."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.events: list[tuple] = []
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._main, daemon=True)
        self.thread.start()

    def _main(self) -> None:
        try:
            with connect(self.url, subprotocols=[SPEC], max_size=None, open_timeout=60) as ws:
                topic_of: dict[int, str] = {}
                for raw in ws:
                    if isinstance(raw, bytes):
                        sub, log_time = struct.unpack_from("<IQ", raw, 1)
                        self.events.append(("message", topic_of[sub], log_time, raw[13:]))
                        continue
                    msg = json.loads(raw)
                    if msg["op"] == "advertise":
                        for ch in msg["channels"]:
                            topic_of[ch["id"]] = ch["topic"]
                            self.events.append(("advertise", ch["topic"], ch["schemaName"]))
                            sub = {"id": ch["id"], "channelId": ch["id"]}
                            ws.send(json.dumps({"op": "subscribe", "subscriptions": [sub]}))
                    elif msg["op"] == "status":
                        self.events.append(("status", msg["message"]))
        except ConnectionClosed:
            return
        except BaseException as exc:
            self.error = exc

    def join(self, timeout: float = 120) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the server did not close the connection"
        assert self.error is None, self.error


@pytest.mark.parametrize(
    ("key", "payload", "expected"),
    [
        ("cosim/@run/r-1/topics.json", b'{"/a": "cosim.A", "/log": "foxglove.Log"}', True),
        ("cosim/@run/r-1/topics.json", b"{}", ("r-1", {})),  # a run with no topics
        ("cosim/@run/r-1/metadata.json", b'{"/a": "cosim.A"}', None),  # another fact
        ("cosim/r-1/topics.json", b'{"/a": "cosim.A"}', None),  # a frame key, not a fact
        ("cosim/@run/r-1/topics.json", b'{"/a": 3}', None),  # a schema that is no name
        ("cosim/@run/r-1/topics.json", b'["/a"]', None),  # not an object
        ("cosim/@run/r-1/topics.json", b"{not json", None),
        ("cosim/@run/r-1/topics.json", b"\xff\xfe", None),  # not UTF-8
    ],
)
def test_a_topic_list_is_read_only_from_its_fact(key: str, payload: bytes, expected) -> None:
    if expected is True:
        expected = ("r-1", {"/a": "cosim.A", "/log": "foxglove.Log"})
    assert zenoh_wire.parse_topics(key, payload) == expected


@pytest.mark.parametrize("wanted", [{"/a", "/b"}, {"/a"}])
def test_announced_topics_wait_for_the_watching_clients_subscribes(wanted: set[str]) -> None:
    """`advertise` returns once the client has subscribed to every new topic, or to the ones
    it wants (then quiet), not at the end of its wait."""
    with (
        FoxgloveLiveSink(port=0, advertise=[("/views", "cosim.Views")]) as live,
        connect(live.url, subprotocols=[SPEC], open_timeout=60) as ws,
    ):
        ids: dict[str, int] = {}

        def subscribe_to(topics: set[str]) -> None:
            while not topics <= set(ids):
                msg = json.loads(ws.recv(timeout=60))
                ids.update({ch["topic"]: ch["id"] for ch in msg.get("channels", [])})
            subs = [{"id": ids[t], "channelId": ids[t]} for t in sorted(topics)]
            ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

        subscribe_to({"/views"})
        assert live.wait_for_subscriber(60)
        result: list[bool] = []
        new = [("/a", "cosim.Views"), ("/b", "cosim.Views")]
        waiting = threading.Thread(target=lambda: result.append(live.advertise(new, 600)))
        waiting.start()
        subscribe_to(wanted)
        waiting.join(120)
        assert not waiting.is_alive(), "advertise waited on after the client had subscribed"
        assert result == [wanted == {"/a", "/b"}]


def test_a_runs_topic_list_is_served_as_a_fact(router) -> None:
    """The list is put on `cosim/@run/<run_id>/topics.json` and answered to a late query."""
    pub = open_client(router.endpoint)
    try:
        with ZenohSink(pub.session, "listed-1") as sink:
            sink.announce_topics({"/a/state": "cosim.AState", "/log": "foxglove.Log"})
            key = zenoh_wire.facts_key("listed-1", zenoh_wire.TOPICS_FACT)
            replies: list = []

            def answered() -> bool:  # until the queryable's declaration reached the router
                replies[:] = [r.ok for r in router.session.get(key, timeout=5.0) if r.ok]
                return bool(replies)

            assert wait_until(answered)
        assert [zenoh_wire.topics_from_sample(s) for s in replies] == [
            ("listed-1", {"/a/state": "cosim.AState", "/log": "foxglove.Log"})
        ]
    finally:
        pub.close()


@pytest.mark.slow
def test_cosim_view_foxglove_announces_a_runs_topics_before_its_first_frame(
    router, tmp_path: Path
) -> None:
    live = FoxgloveLiveSink(port=0, advertise=RUN_TOPICS)
    client = OrderedClient(live.url)
    assert live.wait_for_subscriber(120), "the client did not subscribe"
    stop, ready, stats = threading.Event(), threading.Event(), ViewerStats()
    viewer = threading.Thread(
        target=view,
        args=(router.endpoint,),
        kwargs=dict(foxglove=live, stop=stop, ready=ready, stats=stats),
        daemon=True,
    )
    viewer.start()
    assert ready.wait(120)
    assert wait_routed(router.session, "cosim/probe")
    assert wait_routed(router.session, f"{zenoh_wire.RUN_FACTS}/probe/{zenoh_wire.TOPICS_FACT}")
    pub = open_client(router.endpoint)
    try:
        sink = ZenohSink(pub.session, "fox-view-1")
        options = RunOptions(
            out=tmp_path / "run", overrides=TINY, rerun=False, plots=False, extra_sinks=[sink]
        )
        run = run_scenario(ROOT / "scenarios/grasp_form_rectangle.yaml", options)
        assert sink.errors == 0
        assert wait_until(lambda: stats.frames.get("fox-view-1") == sink.frames_published)
    finally:
        stop.set()
        viewer.join(120)
        pub.close()
    assert not viewer.is_alive() and stats.errors == []
    client.join()

    schemas, expected = mcap_messages(run.run_dir / "recording.mcap")
    assert {"/optim/solutions", "/scene", "/log", "/grasp/state"} <= set(expected)
    events = client.events
    assert not [e for e in events if e[0] == "status" and "nknown channel" in e[1]], events
    first_message = next(i for i, e in enumerate(events) if e[0] == "message")
    advertised_first = {e[1]: e[2] for e in events[:first_message] if e[0] == "advertise"}
    # every topic of the run, the ones first written mid-run too, before the run's first frame
    assert run_topics(run.kind.config, run.kind).items() <= advertised_first.items()
    for topic, messages in expected.items():
        assert advertised_first[topic] == schemas[topic], topic
        got = [(e[2], e[3]) for e in events if e[0] == "message" and e[1] == topic]
        assert len(got) == len(messages), f"{topic}: {len(got)} of {len(messages)}"
        assert got == messages, topic  # the same bytes and log times, in order
