"""The Rerun writer yields the CPU to its run while the run works, and stops yielding once
its input ends (the run then only waits for the .rrd: the "record" stage), so it does not
wait behind every other job of a loaded machine."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from bridge.rerun_process import RerunProcessSink
from tests.conftest import wait_until
from tools import synthetic

pytestmark = pytest.mark.skipif(
    not Path("/proc/self/autogroup").exists(), reason="no autogroup scheduling"
)


def _group_nice(pid: int) -> int | None:
    try:
        return int(Path(f"/proc/{pid}/autogroup").read_text().split()[-1])
    except (OSError, ValueError):
        return None  # the process has ended


def test_restore_priority_sets_the_group_back_to_zero():
    code = (
        "from bridge.background import lower_priority, restore_priority\n"
        "lower_priority(); a = open('/proc/self/autogroup').read().split()[-1]\n"
        "ok = restore_priority(); b = open('/proc/self/autogroup').read().split()[-1]\n"
        "print(a, ok, b)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, start_new_session=True
    )
    assert done.stdout.split() == ["10", "True", "0"], done.stderr


def test_the_writer_stops_yielding_when_its_input_ends(tmp_path):
    sink = RerunProcessSink(tmp_path / "w.rrd", recording_id="priority")
    pid = sink._proc.pid
    try:
        assert wait_until(lambda: _group_nice(pid) == 10)  # lowered while the run works
        for n in range(6000):  # a backlog: the writer is still busy after the input ends
            sink.write(synthetic.state(n))
        assert _group_nice(pid) == 10
        sink.end()
        seen: list[int | None] = []

        def restored() -> bool:
            seen.append(_group_nice(pid))
            return seen[-1] != 10

        assert wait_until(restored)
        assert seen[-1] == 0, seen[-5:]  # restored while it still runs, not ended at 10
    finally:
        sink.close()
