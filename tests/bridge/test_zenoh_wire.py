"""The Zenoh wire format (`bridge/zenoh_wire.py`): keys, run ids, attachments, and frames
rebuilt from real Zenoh samples."""

from __future__ import annotations

import struct

import pytest
import zenoh

from bridge import codec, zenoh_wire
from sim.core.frames import Frame
from tests.conftest import wait_until

# ------------------------------------------------------------------------------- keys


@pytest.mark.parametrize(
    "topic",
    ["/a*", "/a/**", "/$x", "/a$b", "/#", "/a#b", "/a?b", "/?", "/a//b", "//", "/a/", "/", ""],
)
def test_topics_that_cannot_be_a_key_suffix_are_refused(topic: str) -> None:
    with pytest.raises(ValueError, match="cannot be a Zenoh key suffix"):
        zenoh_wire.key_for("run-1", topic)


@pytest.mark.parametrize(
    ("topic", "key"),
    [
        ("/grasp/state", "cosim/run-1/grasp/state"),
        ("grasp/state", "cosim/run-1/grasp/state"),  # the leading slash is optional
        ("/optim/generation", "cosim/run-1/optim/generation"),
        ("/a.b-c_d/e", "cosim/run-1/a.b-c_d/e"),
        ("/x", "cosim/run-1/x"),
        ("/XX/Y", "cosim/run-1/XX/Y"),  # capitals are ordinary characters
    ],
)
def test_key_for_puts_the_topic_under_the_run(topic: str, key: str) -> None:
    assert zenoh_wire.key_for("run-1", topic) == key
    zenoh.KeyExpr(key)  # and Zenoh accepts it as a key expression


def test_live_and_ctl_keys() -> None:
    assert zenoh_wire.PREFIX == "cosim"
    assert zenoh_wire.CTL == "cosim/ctl"
    assert zenoh_wire.LIVE == "cosim/@live"
    assert zenoh_wire.live_key("run-1") == "cosim/@live/run-1"


@pytest.mark.parametrize(
    "run_id", ["a", "A9", "run-1", "x_y.z", "9" * 200, "grasp_form_rectangle-20261212-190000-s1"]
)
def test_run_ids_that_are_one_key_chunk_pass(run_id: str) -> None:
    assert zenoh_wire.check_run_id(run_id) == run_id


@pytest.mark.parametrize(
    "run_id",
    [
        "",
        "ctl",  # reserved
        "@live",
        "-a",  # must start with a letter or digit
        ".a",
        "_a",
        "a/b",
        "a*",
        "a$",
        "a b",
        "a\n",
        "9" * 201,
    ],
)
def test_run_ids_that_are_not_one_plain_chunk_are_refused(run_id: str) -> None:
    message = (
        f"run id {run_id!r} cannot be a Zenoh key chunk: use letters, digits, _ . - "
        "(not 'ctl', at most 200 characters)"
    )
    with pytest.raises(ValueError) as info:
        zenoh_wire.check_run_id(run_id)
    assert str(info.value) == message


@pytest.mark.parametrize(
    ("key", "where"),
    [
        ("cosim/r-1/grasp/state", ("r-1", "/grasp/state")),
        ("cosim/r-1/a/b/c", ("r-1", "/a/b/c")),
        ("cosim/ctl/run", None),  # control queryables
        ("cosim/ctl/status/x", None),
        ("cosim/@live/r-1", None),  # liveliness tokens
        ("cosim/@x/y", None),
        ("cosim/r-1", None),  # no topic
        ("cosim/r-1/", None),
        ("cosim", None),
        ("other/r-1/grasp/state", None),
        ("cosimx/r-1/grasp/state", None),
    ],
)
def test_split_key(key: str, where) -> None:
    assert zenoh_wire.split_key(key) == where


def test_split_key_inverts_key_for() -> None:
    for topic in ("/grasp/state", "/scene", "/optim/solutions"):
        assert zenoh_wire.split_key(zenoh_wire.key_for("r.1", topic)) == ("r.1", topic)


# ------------------------------------------------------------------------------- attachment


@pytest.mark.parametrize("log_time_ns", [0, 1, -5, 2**63 - 1, -(2**63), 1_700_000_000_123_456_789])
def test_attachment_is_little_endian_int64_then_the_schema(log_time_ns: int) -> None:
    frame = Frame("/t", "cosim.SwarmState", log_time_ns, {})
    data = zenoh_wire.attachment_for(frame)
    assert data == struct.pack("<q", log_time_ns) + b"cosim.SwarmState"
    assert len(data) == 8 + len("cosim.SwarmState")
    assert zenoh_wire.parse_attachment(data) == (log_time_ns, "cosim.SwarmState")


def test_attachment_with_a_non_ascii_schema_round_trips() -> None:
    frame = Frame("/t", "x.Zustand\u00e9", 3, {})
    assert zenoh_wire.parse_attachment(zenoh_wire.attachment_for(frame)) == (3, "x.Zustand\u00e9")


@pytest.mark.parametrize("data", [b"", b"\x00" * 7, b"\x00" * 8])
def test_too_short_attachments_are_refused(data: bytes) -> None:
    with pytest.raises(ValueError) as info:
        zenoh_wire.parse_attachment(data)
    assert str(info.value) == "attachment too short for log_time_ns + schema"


def test_the_shortest_attachment_has_a_one_byte_schema() -> None:
    assert zenoh_wire.parse_attachment(struct.pack("<q", 7) + b"s") == (7, "s")


def test_encoding_names_json_and_the_schema() -> None:
    enc = zenoh_wire.encoding_for("cosim.SwarmState")
    assert str(enc) == "application/json;cosim.SwarmState"


# ------------------------------------------------------------------------------- real samples


@pytest.fixture
def samples(router):
    """(put, delete, got): a subscriber on the router's session collects what is put there."""
    got: list[zenoh.Sample] = []
    sub = router.session.declare_subscriber("cosim/**", got.append)

    def put(key: str, payload: bytes, attachment: bytes | None) -> zenoh.Sample:
        n = len(got)
        router.session.put(key, payload, attachment=attachment)
        assert wait_until(lambda: len(got) > n)
        return got[-1]

    def delete(key: str) -> zenoh.Sample:
        n = len(got)
        router.session.delete(key)
        assert wait_until(lambda: len(got) > n)
        return got[-1]

    yield put, delete
    sub.undeclare()


def test_a_frame_survives_the_trip_through_zenoh(samples) -> None:
    put, _ = samples
    frame = Frame("/grasp/state", "cosim.GraspState", -42, {"t": 0.5, "q": [1, 2]})
    sample = put(
        zenoh_wire.key_for("r-1", frame.topic),
        codec.encode(frame),
        zenoh_wire.attachment_for(frame),
    )
    assert zenoh_wire.frame_from_sample(sample) == ("r-1", frame)


def test_samples_that_are_not_frames_give_none(samples) -> None:
    put, delete = samples
    frame = Frame("/grasp/state", "cosim.GraspState", 1, {"t": 0.5})
    good_attachment = zenoh_wire.attachment_for(frame)
    key = zenoh_wire.key_for("r-1", frame.topic)
    assert zenoh_wire.frame_from_sample(put(key, codec.encode(frame), None)) is None
    assert zenoh_wire.frame_from_sample(put(key, codec.encode(frame), b"\x00")) is None
    assert zenoh_wire.frame_from_sample(put(key, b"not json", good_attachment)) is None
    assert zenoh_wire.frame_from_sample(put(key, b"[1, 2]", good_attachment)) is None
    bad_schema = struct.pack("<q", 1) + b"\xff\xfe"
    assert zenoh_wire.frame_from_sample(put(key, codec.encode(frame), bad_schema)) is None
    ctl = put("cosim/ctl/run", codec.encode(frame), good_attachment)
    assert zenoh_wire.frame_from_sample(ctl) is None
    assert zenoh_wire.frame_from_sample(delete(key)) is None


# ------------------------------------------------------------------------------- run facts


def test_facts_keys_round_trip_and_other_keys_are_not_facts() -> None:
    assert zenoh_wire.facts_key("run-1", "scenario.yaml") == "cosim/@run/run-1/scenario.yaml"
    assert zenoh_wire.facts_key("run-1") == "cosim/@run/run-1/**"
    assert zenoh_wire.split_facts_key("cosim/@run/run-1/scenario.yaml") == (
        "run-1",
        "scenario.yaml",
    )
    assert zenoh_wire.split_facts_key("cosim/@run/run-1/a/b") == ("run-1", "a/b")
    for key in ("cosim/run-1/grasp/state", "cosim/@run/run-1", "cosim/@run//x", "cosim/@run/"):
        assert zenoh_wire.split_facts_key(key) is None, key
    with pytest.raises(ValueError):
        zenoh_wire.facts_key("bad/id", "scenario.yaml")


def test_watch_runs_sees_runs_start_and_end_and_runs_already_live(router) -> None:
    session = router.session
    before = session.liveliness().declare_token(zenoh_wire.live_key("early-run"))
    started: list[str] = []
    ended: list[str] = []
    watcher = zenoh_wire.watch_runs(session, started.append, ended.append)
    try:
        assert wait_until(lambda: started == ["early-run"])  # live before the watch began
        token = session.liveliness().declare_token(zenoh_wire.live_key("late-run"))
        assert wait_until(lambda: started == ["early-run", "late-run"])
        assert ended == []
        token.undeclare()
        assert wait_until(lambda: ended == ["late-run"])
        before.undeclare()
        assert wait_until(lambda: ended == ["late-run", "early-run"])
    finally:
        watcher.undeclare()


def test_a_failing_callback_does_not_stop_the_watch(router) -> None:
    session = router.session
    seen: list[str] = []

    def flaky(run_id: str) -> None:
        seen.append(run_id)
        raise RuntimeError("a viewer's bug")

    watcher = zenoh_wire.watch_runs(session, flaky, seen.append)
    try:
        tokens = [session.liveliness().declare_token(zenoh_wire.live_key(f"r{i}")) for i in (1, 2)]
        assert wait_until(lambda: sorted(seen) == ["r1", "r2"])
        for t in tokens:
            t.undeclare()
        assert wait_until(lambda: len(seen) == 4)
    finally:
        watcher.undeclare()
