"""What a user sees on Ctrl-C at the terminal: the run says at once that it is stopping, and a
second Ctrl-C ends it with exit 130 and no helper process left running (the Rerun writer
used to be waited for, then orphaned, and the run ended with rc 1 and a TimeoutExpired)."""

from __future__ import annotations

import os
import pty
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from tests.conftest import wait_until
from tests.tools.test_interrupt import _reader

ROOT = Path(__file__).resolve().parents[2]
LONG = ["--set", "ga.generations=3000", "--set", "ga.population=100"]


def _helpers(pid: int) -> list[int]:
    """The process's children that are cosim helpers (the Rerun writer, the yardstick)."""
    try:
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []
    found = []
    for kid in map(int, kids):
        try:
            cmd = Path(f"/proc/{kid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if "bridge.rerun_process" in cmd or "tools.yardstick" in cmd:
            found.append(kid)
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.parametrize("presses", [1, 2])
def test_ctrl_c_says_it_is_stopping_and_a_second_one_ends_the_run_leaving_nothing(
    tmp_path: Path, presses: int
) -> None:
    master, slave = pty.openpty()
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "tools.cli", "run", "scenarios/grasp_form_rectangle.yaml"]
    proc = subprocess.Popen(
        [*cmd, "--out", str(out), *LONG],
        cwd=ROOT,
        env=dict(os.environ, COLUMNS="100"),
        stdin=slave,
        stdout=slave,
        stderr=slave,
    )
    os.close(slave)
    buf: list[str] = []
    changed = threading.Condition()
    threading.Thread(target=_reader, args=(master, buf, changed), daemon=True).start()

    def shown(text: str) -> bool:
        with changed:
            return changed.wait_for(lambda: text in "".join(buf) or "\0" in buf, timeout=300)

    try:
        assert shown("ga ") and "\0" not in buf, "".join(buf)
        assert wait_until(lambda: len(_helpers(proc.pid)) >= 1, 120), "no Rerun writer started"
        helpers = _helpers(proc.pid)
        proc.send_signal(signal.SIGINT)
        assert shown("stopping at the next safe point"), "".join(buf)
        if presses == 2:
            proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    text = "".join(buf)
    assert rc == 130, text[-2000:]
    assert "Traceback" not in text and "TimeoutExpired" not in text, text[-2000:]
    assert not [p for p in helpers if _alive(p)], "a helper process outlived the run"
    assert (tmp_path / "run.partial" / "result.json").is_file()
