"""`bridge/mcap_sink.py` record by record, read back with the official mcap reader: media
types, schemas and channels registered once, sequences per topic, the flush rule, closing."""

from __future__ import annotations

import json

import pytest
from mcap.reader import make_reader

from bridge import schemas
from bridge.mcap_read import inspect
from bridge.mcap_sink import METADATA_NAME, McapSink, media_type_of
from sim.core.frames import Frame


def summary_of(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [(c.topic, m) for _, c, m in reader.iter_messages(log_time_order=False)]
        header = reader.get_header()
        meta = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        atts = [
            (a.name, a.media_type, a.data, a.log_time, a.create_time)
            for a in reader.iter_attachments()
        ]
    return summary, messages, header, meta, atts


@pytest.mark.parametrize(
    ("name", "media"),
    [
        ("scenario.yaml", "application/yaml"),
        ("a.YML", "application/yaml"),
        ("object.json", "application/json"),
        ("X.JSON", "application/json"),
        ("notes.txt", "application/octet-stream"),
        ("yaml", "application/octet-stream"),
        ("archive.yaml.gz", "application/octet-stream"),
    ],
)
def test_media_type_from_the_file_name(name: str, media: str) -> None:
    assert media_type_of(name) == media


def test_header_metadata_and_attachments(tmp_path) -> None:
    path = tmp_path / "a.mcap"
    McapSink(
        path,
        metadata={"seed": 7, "name": "x"},  # values are stored as text
        attachments={"scenario.yaml": b"k: v", "object.json": b"{}"},
    ).close()
    summary, messages, header, meta, atts = summary_of(path)
    assert header.profile == "" and header.library.startswith("cosim-bridge; ")
    assert meta == [(METADATA_NAME, {"seed": "7", "name": "x"})] and METADATA_NAME == "cosim"
    assert atts == [
        ("scenario.yaml", "application/yaml", b"k: v", 0, 0),
        ("object.json", "application/json", b"{}", 0, 0),
    ]
    assert messages == [] and summary.statistics.message_count == 0


def test_schemas_once_per_name_channels_once_per_topic(tmp_path) -> None:
    path = tmp_path / "s.mcap"
    with McapSink(path, metadata={}) as sink:
        sink.write(Frame("/a/state", "cosim.State", 0, {"i": 0}))
        sink.write(Frame("/b/state", "cosim.State", 1, {"i": 1}))  # same schema, new topic
        sink.write(Frame("/a/state", "cosim.State", 2, {"i": 2}))
        sink.write(Frame("/g", "cosim.Generation", 3, {"generation": 0}))
        assert sink.messages_written == 4
    summary, messages, *_ = summary_of(path)
    assert sorted(s.name for s in summary.schemas.values()) == ["cosim.Generation", "cosim.State"]
    for s in summary.schemas.values():
        assert s.encoding == "jsonschema" and s.data == schemas.schema_bytes(s.name)
    channels = {c.topic: c for c in summary.channels.values()}
    assert set(channels) == {"/a/state", "/b/state", "/g"}
    assert channels["/a/state"].schema_id == channels["/b/state"].schema_id
    assert channels["/g"].schema_id != channels["/a/state"].schema_id
    assert {c.message_encoding for c in channels.values()} == {"json"}
    # sequence numbers count per topic from 0; log and publish time are the frame's
    got = [
        (
            t,
            m.sequence,
            m.log_time,
            m.publish_time,
            json.loads(m.data).get("i"),
        )
        for t, m in messages
    ]
    assert got == [
        ("/a/state", 0, 0, 0, 0),
        ("/b/state", 0, 1, 1, 1),
        ("/a/state", 1, 2, 2, 2),
        ("/g", 0, 3, 3, None),
    ]
    assert {m.channel_id for t, m in messages if t == "/a/state"} == {channels["/a/state"].id}


def test_a_frame_that_cannot_be_encoded_registers_nothing(tmp_path) -> None:
    path = tmp_path / "e.mcap"
    with McapSink(path, metadata={}) as sink:
        with pytest.raises(ValueError):
            sink.write(Frame("/bad", "cosim.Other", 0, {"x": float("nan")}))
        assert sink.messages_written == 0
        sink.write(Frame("/ok", "cosim.State", 1, {}))
    summary, *_ = summary_of(path)
    assert [c.topic for c in summary.channels.values()] == ["/ok"]
    assert [s.name for s in summary.schemas.values()] == ["cosim.State"]


def test_a_topic_keeps_its_schema(tmp_path) -> None:
    with McapSink(tmp_path / "t.mcap", metadata={}) as sink:
        sink.write(Frame("/a", "cosim.State", 0, {}))
        with pytest.raises(ValueError) as info:
            sink.write(Frame("/a", "cosim.Other", 1, {}))
        assert str(info.value) == "topic /a carries cosim.State, got a frame of cosim.Other"
        assert sink.messages_written == 1


def test_writing_after_close_is_refused_and_close_is_idempotent(tmp_path) -> None:
    path = tmp_path / "c.mcap"
    sink = McapSink(path, metadata={})
    sink.write(Frame("/a", "cosim.State", 0, {}))
    sink.close()
    sink.close()
    with pytest.raises(ValueError) as info:
        sink.write(Frame("/a", "cosim.State", 1, {}))
    assert str(info.value) == f"McapSink {path} is closed"
    assert inspect(path).complete and inspect(path).message_count == 1


def test_the_context_manager_closes_on_error(tmp_path) -> None:
    path = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError), McapSink(path, metadata={}) as sink:
        sink.write(Frame("/a", "cosim.State", 0, {}))
        raise RuntimeError("boom")
    assert inspect(path).complete


def test_frames_reach_the_disk_when_the_flush_interval_has_passed(tmp_path) -> None:
    """The flush is checked on every write: with an interval of 0 every frame is in a closed
    chunk on disk at once; with an infinite one nothing is until close (the chunk stays open,
    small chunks notwithstanding)."""
    eager = McapSink(tmp_path / "e.mcap", metadata={}, flush_interval_s=0.0)
    lazy = McapSink(tmp_path / "l.mcap", metadata={}, flush_interval_s=float("inf"))
    try:
        for i in range(5):
            for sink in (eager, lazy):
                sink.write(Frame("/a", "cosim.State", i, {"i": i}))
            assert inspect(eager.path).recovered_messages == i + 1
            assert inspect(lazy.path).recovered_messages == 0
        lazy.flush()  # an explicit flush hands everything over
        assert inspect(lazy.path).recovered_messages == 5
    finally:
        eager.close()
        lazy.close()


def test_the_interval_restarts_at_each_flush(tmp_path) -> None:
    """An interval of one hour: the first write after opening is within it, so nothing is
    flushed; the sink writes into one chunk per hour."""
    sink = McapSink(tmp_path / "h.mcap", metadata={}, flush_interval_s=3600.0)
    try:
        for i in range(3):
            sink.write(Frame("/a", "cosim.State", i, {}))
        assert inspect(sink.path).recovered_messages == 0
    finally:
        sink.close()


def test_chunks_are_zstd_and_bounded_by_chunk_size(tmp_path) -> None:
    path = tmp_path / "z.mcap"
    with McapSink(path, metadata={}, chunk_size=1024) as sink:
        for i in range(400):
            sink.write(Frame("/a", "cosim.State", i, {"i": i, "pad": "x" * 40}))
    summary, *_ = summary_of(path)
    chunks = summary.chunk_indexes
    assert len(chunks) > 10 and {c.compression for c in chunks} == {"zstd"}
    assert all(c.uncompressed_size < 1024 + 200 for c in chunks)
