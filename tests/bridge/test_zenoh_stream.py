"""ZenohSink → router → ZenohRecorder over real sessions on loopback."""

import threading
import time
from collections import defaultdict
from pathlib import Path

import pytest
import zenoh

from bridge import zenoh_wire
from bridge.mcap_read import read_frames, read_metadata
from bridge.replay import frames_equal
from bridge.zenoh_record import ZenohRecorder
from bridge.zenoh_session import ZenohSessionError, free_port, open_client, open_router
from bridge.zenoh_sink import ZenohSink
from sim.core.frames import Frame
from tests.conftest import wait_routed, wait_until
from tools import synthetic

ROOT = Path(__file__).resolve().parents[2]
SMALL = ["ga.population=20", "ga.generations=10", "refine.solutions=1", "verify.solutions=1"]


def by_topic(frames):
    out = defaultdict(list)
    for f in frames:
        out[f.topic].append(f)
    return dict(out)


def test_wire_round_trip_and_keys():
    frame = Frame("/grasp/state", "cosim.State", -5, {"x": 1.5})
    assert zenoh_wire.key_for("r-1", frame.topic) == "cosim/r-1/grasp/state"
    assert zenoh_wire.split_key("cosim/r-1/grasp/state") == ("r-1", "/grasp/state")
    assert zenoh_wire.split_key("cosim/ctl/run") is None
    assert zenoh_wire.parse_attachment(zenoh_wire.attachment_for(frame)) == (-5, "cosim.State")
    for bad in ("ctl", "a/b", "x*", "", "@live"):
        with pytest.raises(ValueError):
            zenoh_wire.check_run_id(bad)


def test_client_without_router_fails_instead_of_waiting():
    # without a router the call returns an error rather than blocking until one appears
    # (the thread's join timeout is only a guard against hanging the suite)
    outcome: list[BaseException] = []

    def connect() -> None:
        try:
            open_client(f"tcp/127.0.0.1:{free_port()}")
        except BaseException as exc:
            outcome.append(exc)

    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(120)
    assert not thread.is_alive(), "open_client blocked without a router"
    assert len(outcome) == 1 and isinstance(outcome[0], ZenohSessionError)
    assert "could not connect" in str(outcome[0])


def test_synthetic_stream_recorded_exactly_and_liveliness(router, tmp_path):
    frames = list(synthetic.run(300, 20))
    pub = open_client(router.endpoint)
    rec = open_client(router.endpoint)
    alive: list[str] = []
    lv = rec.session.liveliness().declare_subscriber(
        "cosim/@live/*",
        lambda s: alive.append(f"{str(s.kind).split('.')[-1]}:{s.key_expr}"),
        history=True,
    )
    try:
        recorder = ZenohRecorder(rec.session, tmp_path / "rec.mcap")
        assert wait_routed(pub.session, "cosim/synthetic-1/probe")
        with ZenohSink(pub.session, "synthetic-1") as sink:
            for frame in frames:
                sink.write(frame)
            assert wait_until(lambda: "PUT:cosim/@live/synthetic-1" in alive)
            assert wait_until(lambda: recorder.frames == len(frames))
        assert wait_until(lambda: "DELETE:cosim/@live/synthetic-1" in alive)
        recorder.close()
    finally:
        lv.undeclare()
        pub.close()
        rec.close()
    got = list(read_frames(tmp_path / "rec.mcap"))
    assert read_metadata(tmp_path / "rec.mcap")["run_id"] == "synthetic-1"
    want, have = by_topic(frames), by_topic(got)
    assert set(want) == set(have)
    for topic in want:
        assert frames_equal(want[topic], have[topic]) is None, topic
    assert recorder.skipped == 0 and recorder.errors == []


@pytest.mark.slow
def test_real_run_streamed_and_recorded_equals_its_own_mcap(router, tmp_path):
    from tools.runner import RunOptions, run_scenario

    pub = open_client(router.endpoint)
    rec = open_client(router.endpoint)
    try:
        recorder = ZenohRecorder(rec.session, tmp_path / "zenoh.mcap", "cosim/grasp-run/**")
        assert wait_routed(pub.session, "cosim/grasp-run/probe")
        sink = ZenohSink(pub.session, "grasp-run")
        options = RunOptions(
            out=tmp_path / "run", overrides=SMALL, rerun=False, plots=False, extra_sinks=[sink]
        )
        outcome = run_scenario(ROOT / "scenarios/grasp_form_rectangle.yaml", options)
        own = list(read_frames(outcome.run_dir / "recording.mcap"))
        assert sink.frames_published == len(own) and sink.errors == 0
        assert wait_until(lambda: recorder.frames == len(own))
        recorder.close()
    finally:
        pub.close()
        rec.close()
    want, have = by_topic(own), by_topic(read_frames(tmp_path / "zenoh.mcap"))
    assert (
        set(want)
        == set(have)
        == {
            "/grasp/state",
            "/log",
            "/optim/generation",
            "/optim/quality",
            "/optim/solutions",
            "/scene",
            "/verification",
            "/views",
        }
    )
    for topic in want:
        assert frames_equal(want[topic], have[topic]) is None, topic


def test_recorder_writes_every_run_to_a_file_of_its_own_and_skips_foreign_samples(router, tmp_path):
    """One run: the file is --out itself. A second run: each run in `<stem>-<run_id>.mcap`
    (the first file renamed while open), every frame of each in its own file, said at once."""
    pub = open_client(router.endpoint)
    rec = open_client(router.endpoint)
    said: list[tuple[str, Path]] = []
    try:
        recorder = ZenohRecorder(
            rec.session, tmp_path / "one.mcap", on_run=lambda r, p: said.append((r, p))
        )
        assert wait_routed(pub.session, "cosim/run-a/probe")
        a, b = ZenohSink(pub.session, "run-a"), ZenohSink(pub.session, "run-b")
        a.write(synthetic.state(0))
        assert wait_until(lambda: recorder.frames == 1)
        assert recorder.paths == {"run-a": tmp_path / "one.mcap"}
        b.write(synthetic.state(1))
        pub.session.put("cosim/run-a/cosim/obs", b"{}")  # no frame attachment
        a.write(synthetic.state(2))
        assert wait_until(lambda: recorder.frames == 3 and recorder.skipped == 1)
        a.close()
        b.close()
        recorder.close()
    finally:
        pub.close()
        rec.close()
    files = {"run-a": tmp_path / "one-run-a.mcap", "run-b": tmp_path / "one-run-b.mcap"}
    assert recorder.paths == files and not (tmp_path / "one.mcap").exists()
    assert said == [
        ("run-a", tmp_path / "one.mcap"),
        ("run-a", files["run-a"]),
        ("run-b", files["run-b"]),
    ]
    got = {r: [f.log_time_ns for f in read_frames(p)] for r, p in files.items()}
    assert got == {"run-a": [0, 2 * synthetic.STEP_NS], "run-b": [synthetic.STEP_NS]}
    assert read_metadata(files["run-b"])["run_id"] == "run-b"


def test_slow_subscriber_blocks_but_memory_stays_bounded(router):
    """BLOCK backpressure: a subscriber taking 0.3 ms per sample paces the publisher: 120 MB
    of payload pass while the backlog in flight (samples put but not yet received: TCP
    buffers, Zenoh queues) stays under 100 MB, so nothing piles up without bound, and the
    subscriber gets every sample in order. (Resident memory over such a stream is measured
    by `python -m tools.bench.zenoh`.)"""
    pub = open_client(router.endpoint)
    sub = open_client(router.endpoint)
    got: list[int] = []

    def slow(sample: zenoh.Sample) -> None:
        got.append(int.from_bytes(sample.payload.to_bytes()[:4], "little"))
        time.sleep(0.0003)

    try:
        s = sub.session.declare_subscriber("cosim/slow/**", slow)
        assert wait_routed(pub.session, "cosim/slow/x")
        publisher = pub.session.declare_publisher(
            "cosim/slow/x", congestion_control=zenoh.CongestionControl.BLOCK
        )
        filler = bytes(20_000)
        n = 6000
        lag_max = 0
        for i in range(n):
            publisher.put(i.to_bytes(4, "little") + filler)
            if i % 200 == 0:
                lag_max = max(lag_max, i - len(got))
        assert wait_until(lambda: len(got) == n, 120)
        assert got == list(range(n))
        # the backlog in flight (TCP buffers, Zenoh queues) stays under ~100 MB of payload
        assert lag_max * 20_000 < 100e6, lag_max
        s.undeclare()
    finally:
        pub.close()
        sub.close()


def test_sink_survives_a_closed_session():
    opened = open_router()
    sink = ZenohSink(opened.session, "r1", warn=lambda m: None)
    sink.write(synthetic.state(0))
    opened.close()
    sink.write(synthetic.state(1))  # must not raise: the run goes on
    sink.close()
    assert sink.frames_published == 1 and sink.errors == 1


def test_threads_share_one_sink_session(router):
    # Several sinks on one session from several threads: each run id keeps its own frames.
    pub = open_client(router.endpoint)
    seen: dict[str, list[int]] = defaultdict(list)
    s = pub.session.declare_subscriber(
        "cosim/**", lambda smp: seen[str(smp.key_expr).split("/")[1]].append(1)
    )  # on the sinks' own session: delivered locally, no router round trip to wait for

    def work(name: str) -> None:
        with ZenohSink(pub.session, name) as sink:
            for i in range(200):
                sink.write(synthetic.state(i))

    threads = [threading.Thread(target=work, args=(f"t{k}",)) for k in range(3)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert wait_until(lambda: all(len(seen[f"t{k}"]) == 200 for k in range(3)))
    s.undeclare()
    pub.close()
