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


def last_words(stderr: BinaryIO, code: int) -> str:
    """What a failed helper said last (the exception line of its traceback), from the file its
    stderr went to; its exit status when it said nothing."""
    stderr.seek(0)
    lines = stderr.read().decode(errors="replace").strip().splitlines()
    return lines[-1] if lines else f"exit status {code}"
