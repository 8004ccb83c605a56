"""The .rrd written by a process of its own (bridge.rerun_process): the same recording as the
in-process sink, a clear error when the child fails, and a complete file when the run's process
dies without closing it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.background import python
from bridge.rerun_process import RerunProcessSink
from bridge.rerun_sink import RerunSink
from tests.conftest import wait_until
from tools import synthetic

ROOT = Path(__file__).resolve().parents[2]


def entity_rows(path: Path) -> dict[str, int]:
    rows: dict[str, int] = {}
    for c in RrdReader(str(path)).stream():
        rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    return rows


@pytest.mark.slow
def test_the_process_writes_the_recording_the_sink_would(tmp_path: Path) -> None:
    frames = list(synthetic.run(60, 6))
    with RerunProcessSink(tmp_path / "child.rrd", recording_id="run-1") as sink:
        for frame in frames:
            sink.write(frame)
    with RerunSink(tmp_path / "here.rrd", recording_id="run-1") as here:
        for frame in frames:
            here.write(frame)
    rows = entity_rows(tmp_path / "child.rrd")
    assert rows == entity_rows(tmp_path / "here.rrd")
    assert sum(rows.values()) > len(frames)  # scenes and series, not only a blueprint
    (recording,) = RrdReader(str(tmp_path / "child.rrd")).recordings()
    assert recording.recording_id == "run-1"


def test_a_helper_imports_what_the_run_can_import(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a folder only this process put on sys.path, and a folder that is not the project's
    extra = tmp_path / "extra"
    extra.mkdir()
    (extra / "only_here.py").write_text("import bridge.rerun_process\nprint('found')\n")
    monkeypatch.syspath_prepend(str(extra))
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("PYTHONPATH", raising=False)
    cmd, env = python("only_here")
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout == "found\n", done.stderr


@pytest.mark.slow
def test_end_lets_the_child_finish_and_close_waits_for_it(tmp_path: Path) -> None:
    sink = RerunProcessSink(tmp_path / "r.rrd", recording_id="r")
    for frame in synthetic.run(10, 3):
        sink.write(frame)
    sink.end()
    sink.end()  # twice is once
    assert wait_until(lambda: sink._proc.poll() is not None)  # finishes without close()
    sink.close()
    sink.close()
    assert entity_rows(tmp_path / "r.rrd")


@pytest.mark.slow
def test_a_failing_child_is_reported_at_close(tmp_path: Path) -> None:
    target = tmp_path / "no" / "such" / "folder" / "r.rrd"
    sink = RerunProcessSink(target, recording_id="r")
    for frame in synthetic.run(200, 6):  # enough to fill the pipe if nobody reads it
        sink.write(frame)
    with pytest.raises(RuntimeError, match=r"the Rerun recording .*r\.rrd failed: "):
        sink.close()


DIES = """
import os, sys
from bridge.background import python
from bridge.rerun_process import RerunProcessSink
from tools import synthetic
sink = RerunProcessSink(sys.argv[1], recording_id="dead")
for frame in synthetic.run(40, 4):
    sink.write(frame)
sink._send()
print(sink._proc.pid, flush=True)
os._exit(9)  # no close(), no clean-up: as if killed
"""


@pytest.mark.slow
def test_the_recording_is_complete_when_the_run_dies(tmp_path: Path) -> None:
    rrd = tmp_path / "dead.rrd"
    proc = subprocess.run(
        [sys.executable, "-c", DIES, str(rrd)], cwd=ROOT, capture_output=True, text=True
    )
    assert proc.returncode == 9, proc.stderr
    child = int(proc.stdout.strip())

    def gone() -> bool:  # exited: no such process, or a zombie nobody has reaped yet
        try:
            stat = Path(f"/proc/{child}/stat").read_text()
        except FileNotFoundError:
            return True
        return stat.rsplit(")", 1)[1].split()[0] in ("Z", "X")

    assert wait_until(gone)
    rows = entity_rows(rrd)
    assert sum(rows.values()) > 0
