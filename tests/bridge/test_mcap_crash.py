"""A writer SIGKILLed mid-stream keeps every frame written before its last flush.

Nothing here depends on speed: the child says when its sink has flushed (and how many frames
it had written then), the parent kills it right after such a report and checks that all of
those frames come back, and that the same stream without flushing loses them."""

import queue
import signal
import subprocess
import sys
import threading

import pytest

from bridge.mcap_read import inspect, read_frames

CHILD = """
import sys, time
from tools import synthetic
from bridge.mcap_sink import McapSink

class Reporting(McapSink):
    def flush(self):
        super().flush()
        print(self.messages_written, flush=True)  # everything up to here is with the OS

sink = Reporting(
    sys.argv[1], metadata={"scenario": "crash"}, attachments={"scenario.yaml": b"k: v"},
    flush_interval_s=0.05,
)
# control: the mcap defaults (1 MB chunks, no flushing)
control = McapSink(sys.argv[2], metadata={}, chunk_size=1024 * 1024, flush_interval_s=float("inf"))
n = 0
while True:
    for s in (control, sink):
        s.write(synthetic.state(n))
    n += 1
    time.sleep(0.0005)
"""


def read_lines(stream, count: int, timeout_s: float = 120.0) -> list[str]:
    """`count` lines from a child's stdout; fails (instead of hanging) if they never come."""
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in stream], daemon=True).start()
    try:
        return [lines.get(timeout=timeout_s) for _ in range(count)]
    except queue.Empty:
        raise AssertionError(f"the child reported fewer than {count} flushes") from None


@pytest.mark.slow
def test_sigkill_keeps_every_frame_written_before_the_last_flush(tmp_path):
    path, control = tmp_path / "run.mcap", tmp_path / "control.mcap"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(control)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        flushed = [int(x) for x in read_lines(child.stdout, 4)]
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait(60)
    assert child.returncode == -signal.SIGKILL
    assert flushed == sorted(flushed) and flushed[-1] > flushed[0] > 0

    s = inspect(path)
    assert not s.complete and s.error
    assert s.metadata == {"scenario": "crash"} and s.attachments == ["scenario.yaml"]
    # every frame written before the last reported flush, maybe a few more since
    assert s.recovered_messages >= flushed[-1], (flushed, s)
    frames = list(read_frames(path, allow_truncated=True))
    assert len(frames) == s.recovered_messages
    assert [f.log_time_ns for f in frames] == [i * 5_000_000 for i in range(len(frames))]

    # the same stream without our flushing: those frames are lost (why McapSink flushes);
    # the control got every frame first, so it wrote at least as many
    assert inspect(control).recovered_messages < flushed[-1]
