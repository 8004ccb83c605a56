"""A writer SIGKILLed mid-stream keeps all but about the last second of frames."""

import os
import signal
import subprocess
import sys
import time

import pytest

from bridge.mcap_read import inspect, read_frames

RATE = 200  # frames per second, as a sim streaming at 200 Hz

CHILD = """
import sys, time
from tools import synthetic
from bridge.mcap_sink import McapSink

sinks = [
    McapSink(sys.argv[1], metadata={"scenario": "crash"}, attachments={"scenario.yaml": b"k: v"}),
    # control: the mcap defaults (1 MB chunks, no flushing)
    McapSink(sys.argv[2], metadata={}, chunk_size=1024 * 1024, flush_interval_s=float("inf")),
]
rate = int(sys.argv[3])
n, t0, report = 0, time.monotonic(), 1
while True:
    due = int((time.monotonic() - t0) * rate)
    while n < due:
        for sink in sinks:
            sink.write(synthetic.state(n))
        n += 1
    if time.monotonic() - t0 >= report:
        print(n, flush=True)
        report += 1
    time.sleep(0.001)
"""


@pytest.mark.slow
def test_sigkill_keeps_all_but_the_last_second(tmp_path):
    path, control = tmp_path / "run.mcap", tmp_path / "control.mcap"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(control), str(RATE)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        counts = [int(child.stdout.readline()) for _ in range(3)]
        time.sleep(0.3)
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait(5)
    assert child.returncode == -signal.SIGKILL
    written = counts[-1] + int(0.3 * RATE)  # roughly, at the kill
    assert counts[-1] > 2 * RATE, f"child too slow to make the test meaningful: {counts}"

    s = inspect(path)
    assert not s.complete and s.error
    assert s.metadata == {"scenario": "crash"} and s.attachments == ["scenario.yaml"]
    assert written - RATE <= s.recovered_messages <= written + RATE, (counts, s)
    frames = list(read_frames(path, allow_truncated=True))
    assert [f.log_time_ns for f in frames] == [i * 5_000_000 for i in range(len(frames))]

    # the same stream without our flushing: nothing survives (why McapSink flushes)
    assert inspect(control).recovered_messages < s.recovered_messages - RATE
    print(
        f"reported {counts}, ~{written} at kill, recovered {s.recovered_messages}", file=sys.stderr
    )
    assert os.path.getsize(control) < os.path.getsize(path)
