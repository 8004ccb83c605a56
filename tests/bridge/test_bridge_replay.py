import dataclasses

import pytest
from rerun.chunk import RrdReader

from bridge.mcap_read import read_frames
from bridge.mcap_sink import McapSink
from bridge.replay import frames_equal, replay_to_rerun
from bridge.rerun_sink import RerunSink
from sim.core.frames import Frame
from tools import synthetic


def entity_rows(path):
    rows: dict[str, int] = {}
    for c in RrdReader(path).stream():
        rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    return rows


def test_mcap_round_trip_and_replay_to_rerun(tmp_path):
    frames = list(synthetic.run(60, 6))
    with McapSink(tmp_path / "run.mcap", metadata={}) as sink:
        for frame in frames:
            sink.write(frame)
    assert frames_equal(frames, read_frames(tmp_path / "run.mcap")) is None

    n = replay_to_rerun(tmp_path / "run.mcap", tmp_path / "replay.rrd", "run-1")
    assert n == len(frames)
    with RerunSink(tmp_path / "direct.rrd", recording_id="run-1") as direct:
        for frame in frames:
            direct.write(frame)
    assert entity_rows(tmp_path / "replay.rrd") == entity_rows(tmp_path / "direct.rrd")
    (recording,) = RrdReader(tmp_path / "replay.rrd").recordings()
    assert recording.recording_id == "run-1"


BASE = [
    Frame("/a/state", "cosim.State", 0, {"x": [1.0, 2.0], "m": {"k": 1}}),
    Frame("/a/state", "cosim.State", 5, {"x": [1.5, 2.0], "m": {"k": 1}}),
]


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"topic": "/b/state"}, "frame 1 (/a/state): topic '/a/state' != '/b/state'"),
        ({"schema": "cosim.X"}, "schema 'cosim.State' != 'cosim.X'"),
        ({"log_time_ns": 6}, "log_time_ns 5 != 6"),
        (
            {"data": {"x": [1.5, 2.5], "m": {"k": 1}}},
            "frame 1 (/a/state at 5): data/x/1: 2.0 != 2.5",
        ),
        ({"data": {"x": [1.5], "m": {"k": 1}}}, "data/x: length 2 != 1"),
        ({"data": {"x": [1.5, 2.0], "m": {}}}, "data/m/k: missing in the second"),
        ({"data": {"x": [1.5, 2.0], "m": {"k": True}}}, "data/m/k: 1 (int) != True (bool)"),
    ],
)
def test_frames_equal_names_the_first_difference(change, expected):
    other = [BASE[0], dataclasses.replace(BASE[1], **change)]
    found = frames_equal(BASE, other)
    assert found is not None and expected in found


def test_frames_equal_lengths_and_tolerance():
    assert frames_equal(BASE, BASE) is None
    assert frames_equal(BASE, BASE[:1]) == "frame 1: the second stream ended early"
    assert frames_equal([], BASE) == "frame 0: the first stream ended early"
    close = [BASE[0], dataclasses.replace(BASE[1], data={"x": [1.5 + 1e-12, 2.0], "m": {"k": 1}})]
    assert frames_equal(BASE, close) is not None
    assert frames_equal(BASE, close, rel_tol=1e-9) is None
    assert (
        frames_equal([BASE[0]], [dataclasses.replace(BASE[0], data={"x": [1, 2], "m": {"k": 1}})])
        is None
    )
