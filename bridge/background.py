"""Helper processes of a run: started so they import what the run imports, and kept from
taking the run's core.

Helpers such as the Rerun writer run in sessions of their own so that a Ctrl-C at the terminal
reaches only the run. On Linux with autogroup scheduling every session is a group that gets an
equal share of the CPUs whatever its processes' nice values; the group's own nice value
(/proc/self/autogroup) is what counts, so both are set. Measured on 2 cores: the rectangle's GA
beside the Rerun writer and the yardstick took 1.85 s with the writer at the same priority,
1.5 s lowered (1.4 s alone).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import time
from typing import IO, BinaryIO


def python(module: str, *args: str) -> tuple[list[str], dict[str, str]]:
    """The command and environment that run `python -m module args` with this process's
    interpreter and import path (as a multiprocessing child gets it), wherever it was started
    from and whatever it added to sys.path."""
    path = os.pathsep.join(p or os.getcwd() for p in sys.path)
    return [sys.executable, "-m", module, *args], dict(os.environ, PYTHONPATH=path)


def start(
    module: str, *args: str, stdout: int | IO[bytes] = subprocess.DEVNULL
) -> tuple[subprocess.Popen[bytes], IO[bytes]]:
    """`python -m module args` as a helper: its stdin a pipe, in a session of its own (a
    Ctrl-C at the terminal reaches only the run, which stops it), its stderr kept in a
    temporary file for `last_words`. The caller closes that file."""
    stderr = tempfile.TemporaryFile()  # noqa: SIM115 (the caller closes it)
    cmd, env = python(module, *args)
    proc = subprocess.Popen(
        cmd, env=env, stdin=subprocess.PIPE, stdout=stdout, stderr=stderr, start_new_session=True
    )
    return proc, stderr


def lower_priority(nice: int = 10) -> None:
    with contextlib.suppress(OSError, AttributeError):
        os.nice(nice)
    with contextlib.suppress(OSError), open("/proc/self/autogroup", "w") as group:
        group.write(str(nice))


def restore_priority(tries: int = 20) -> bool:
    """Back to the run's share of the CPUs once the run only waits for this helper (its
    input ended): the group's nice value back to 0, which needs no privilege (only a
    negative one does; the kernel refuses a change within 0.1 s of the last with EAGAIN,
    so it is tried again). The process's own nice value cannot be lowered without the
    right to, but alone in its group it does not count. Measured by `tools.bench.record`
    on a shared 2-core machine (load about 2): the writer handed grasp_form_rectangle's
    1921 frames took 5.9 s lowered throughout, 1.5 s restored (median of 5).
    True when the group's value was set (False without autogroup scheduling)."""
    for _ in range(tries):
        try:
            with open("/proc/self/autogroup", "w") as group:
                group.write("0")
            return True
        except BlockingIOError:  # EAGAIN: changed less than 0.1 s ago
            time.sleep(0.11)
        except OSError:
            return False
    return False


def last_words(stderr: BinaryIO, code: int) -> str:
    """What a failed helper said last (the exception line of its traceback), from the file its
    stderr went to; its exit status when it said nothing."""
    stderr.seek(0)
    lines = stderr.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else f"exit status {code}"
