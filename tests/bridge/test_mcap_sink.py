import json
import math

import pytest
from mcap.reader import make_reader
from mcap.well_known import MessageEncoding, SchemaEncoding

from bridge.mcap_read import inspect, read_attachment, read_frames, read_metadata
from bridge.mcap_sink import McapSink
from sim.core.frames import Frame
from tools import synthetic

META = {"scenario": "grasp-box", "seed": "7", "version": "0.1.0"}
YAML = b"kind: grasp\nname: grasp-box\n"


def write(path, frames, **kwargs):
    with McapSink(path, metadata=META, attachments={"scenario.yaml": YAML}, **kwargs) as sink:
        for frame in frames:
            sink.write(frame)
    return path


def test_official_reader_sees_json_schema_channels_sequences_and_times(tmp_path):
    frames = list(synthetic.run(50, 5))
    path = write(tmp_path / "run.mcap", frames)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(frames)
        assert summary.chunk_indexes, "chunked with an index"
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        topics = {ch.topic: ch for ch in summary.channels.values()}
        assert set(topics) == {"/scene", "/grasp/state", "/optim/generation"}
        for ch in topics.values():
            assert ch.message_encoding == MessageEncoding.JSON
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == SchemaEncoding.JSONSchema
            assert json.loads(schema.data)["title"] == schema.name
        assert summary.schemas[topics["/scene"].schema_id].name == "foxglove.SceneUpdate"
        assert len(summary.schemas) == 3
        seqs: dict[str, list[int]] = {}
        got = []
        for _, channel, message in reader.iter_messages(log_time_order=False):
            assert message.log_time == message.publish_time
            seqs.setdefault(channel.topic, []).append(message.sequence)
            got.append((channel.topic, message.log_time, json.loads(message.data)))
        assert got == [(f.topic, f.log_time_ns, f.data) for f in frames]
        for topic, seq in seqs.items():
            assert seq == list(range(len(seq))), topic
        (meta,) = list(reader.iter_metadata())
        assert (meta.name, meta.metadata) == ("cosim", META)
        (att,) = list(reader.iter_attachments())
        assert (att.name, att.media_type, att.data) == ("scenario.yaml", "application/yaml", YAML)


def test_json_is_compact_and_key_sorted(tmp_path):
    frame = Frame("/a/state", "cosim.State", 1, {"b": 1.5, "a": [1, 2], "c": {"z": 1, "y": "é"}})
    path = write(tmp_path / "a.mcap", [frame])
    with open(path, "rb") as f:
        (_, _, message) = next(make_reader(f).iter_messages())
    assert message.data == '{"a":[1,2],"b":1.5,"c":{"y":"é","z":1}}'.encode()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_inf_raise_clearly_and_write_nothing(tmp_path, bad):
    sink = McapSink(tmp_path / "nan.mcap", metadata={})
    sink.write(Frame("/a/state", "cosim.State", 0, {"ok": 1.0}))
    with pytest.raises(ValueError, match=r"/a/state at log_time_ns=5 has a NaN or infinite"):
        sink.write(Frame("/a/state", "cosim.State", 5, {"x": {"y": [1.0, bad]}}))
    with pytest.raises(ValueError, match="NaN"):
        sink.write(Frame("/b/state", "cosim.State", 6, {"x": bad}))
    sink.close()
    assert [f.log_time_ns for f in read_frames(sink.path)] == [0]
    assert [t.topic for t in inspect(sink.path).topics] == ["/a/state"]


def test_non_json_data_raises_type_error(tmp_path):
    with McapSink(tmp_path / "t.mcap", metadata={}) as sink, pytest.raises(TypeError, match="/a"):
        sink.write(Frame("/a", "cosim.State", 0, {"x": object()}))


def test_one_schema_per_topic(tmp_path):
    with McapSink(tmp_path / "s.mcap", metadata={}) as sink:
        sink.write(Frame("/a", "cosim.State", 0, {}))
        with pytest.raises(ValueError, match=r"carries cosim\.State"):
            sink.write(Frame("/a", "cosim.Other", 1, {}))


def test_small_chunks_and_wall_clock_flush(tmp_path):
    frames = [synthetic.state(i) for i in range(3000)]
    path = write(tmp_path / "c.mcap", frames, chunk_size=4096)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 20
    assert all(c.uncompressed_size < 4096 + 1024 for c in chunks)
    # flush_interval_s=0 closes a chunk after every message: the file is readable while open
    sink = McapSink(tmp_path / "f.mcap", metadata={}, flush_interval_s=0.0)
    for frame in frames[:10]:
        sink.write(frame)
    assert inspect(sink.path).recovered_messages == 10
    sink.close()


def test_read_back_helpers(tmp_path):
    frames = list(synthetic.run(30, 4))
    path = write(tmp_path / "r.mcap", frames)
    assert list(read_frames(path)) == frames
    assert read_metadata(path) == META
    assert read_attachment(path, "scenario.yaml") == YAML
    with pytest.raises(KeyError, match="no attachment"):
        read_attachment(path, "missing.yaml")
    with pytest.raises(KeyError, match="no metadata record"):
        read_metadata(path, "other")
    s = inspect(path)
    assert s.complete and s.error is None
    assert s.message_count == s.recovered_messages == len(frames)
    assert s.metadata == META and s.attachments == ["scenario.yaml"]
    assert "complete, 64 messages" in s.render() and "seed=7" in s.render()
    by_topic = {t.topic: t for t in s.topics}
    assert by_topic["/scene"].schema == "foxglove.SceneUpdate"
    assert by_topic["/scene"].message_count == 30
    assert by_topic["/optim/generation"].timeline == "generation"
    assert s.time_range == {
        "generation": (0, 3),
        "sim_time": (0, 29 * synthetic.STEP_NS),
    }


def test_truncated_file_is_recovered_by_linear_scan(tmp_path):
    frames = [synthetic.state(i) for i in range(2000)]
    path = write(tmp_path / "t.mcap", frames, chunk_size=2048)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    s = inspect(cut)
    assert not s.complete and s.error
    assert 0.4 * len(frames) < s.recovered_messages < 0.7 * len(frames)
    assert s.metadata == META and s.attachments == ["scenario.yaml"]
    assert [t.schema for t in s.topics] == ["cosim.State"]
    assert f"TRUNCATED (the writer did not finish), recovered {s.recovered_messages}" in s.render()
    with pytest.raises(ValueError, match="allow_truncated"):
        list(read_frames(cut))
    recovered = list(read_frames(cut, allow_truncated=True))
    assert recovered == frames[: len(recovered)]
    assert read_attachment(cut, "scenario.yaml") == YAML
    assert read_metadata(cut) == META


def test_attachments_and_metadata_added_after_the_start(tmp_path):
    """A recorder learns the scenario late (`attach`, `add_metadata`): the official reader
    sees them with their media types; the last metadata record of a name wins; a closed
    sink refuses both."""
    path = tmp_path / "late.mcap"
    sink = McapSink(path, metadata=META)
    sink.write(synthetic.state(0))
    sink.attach("scenario.yaml", YAML)
    sink.attach("object.json", b"{}")
    sink.add_metadata("cosim", {"scenario": "late", "seed": 3})
    sink.close()
    with open(path, "rb") as f:
        found = {a.name: (a.media_type, bytes(a.data)) for a in make_reader(f).iter_attachments()}
    assert found == {
        "scenario.yaml": ("application/yaml", YAML),
        "object.json": ("application/json", b"{}"),
    }
    assert read_attachment(path, "scenario.yaml") == YAML
    assert read_metadata(path) == {"scenario": "late", "seed": "3"}
    with pytest.raises(ValueError, match="closed"):
        sink.attach("x.txt", b"x")
    with pytest.raises(ValueError, match="closed"):
        sink.add_metadata("cosim", {})
