import pytest

from bridge.mcap_sink import McapSink
from bridge.rerun_sink import RerunSink
from bridge.sink import FanOut, Sink
from sim.core.frames import Frame

FRAME = Frame("/x/state", "cosim.State", 0, {"a": 1})


class Recorder:
    def __init__(self, fail_close: bool = False) -> None:
        self.frames: list[Frame] = []
        self.closed = False
        self.fail_close = fail_close

    def write(self, frame: Frame) -> None:
        self.frames.append(frame)

    def close(self) -> None:
        self.closed = True
        if self.fail_close:
            raise RuntimeError("boom")


def test_fanout_writes_each_frame_to_every_sink():
    a, b = Recorder(), Recorder()
    with FanOut([a, b]) as fan:
        fan.write(FRAME)
        fan.write(FRAME)
    assert a.frames == b.frames == [FRAME, FRAME]
    assert a.closed and b.closed


def test_fanout_closes_all_even_when_one_raises():
    a, bad, c = Recorder(), Recorder(fail_close=True), Recorder()
    fan = FanOut([a, bad, c])
    with pytest.raises(RuntimeError, match="boom"):
        fan.close()
    assert a.closed and bad.closed and c.closed
    fan.close()  # idempotent: no second raise


def test_fanout_groups_several_close_errors():
    fan = FanOut([Recorder(fail_close=True), Recorder(fail_close=True)])
    with pytest.raises(ExceptionGroup) as info:
        fan.close()
    assert len(info.value.exceptions) == 2


def test_context_manager_closes_on_error():
    a = Recorder()
    with pytest.raises(ValueError), FanOut([a]):
        raise ValueError("in the body")
    assert a.closed


def test_real_sinks_satisfy_the_protocol(tmp_path):
    mcap = McapSink(tmp_path / "a.mcap", metadata={})
    rrd = RerunSink(tmp_path / "a.rrd", recording_id="proto")
    with FanOut([mcap, rrd]) as fan:
        assert all(isinstance(s, Sink) for s in fan.sinks)
        fan.write(FRAME)
    assert mcap.messages_written == 1 and rrd.frames_written == 1
