"""The `cosim` console script. The CLI's imports take a second or more (typer, rich, numpy,
then a command's own); a Ctrl-C among them was a 30-line KeyboardInterrupt traceback. Here
it is a quiet exit 130, like a Ctrl-C anywhere else."""

from __future__ import annotations

import sys

EXIT_INTERRUPTED = 130


def main() -> None:
    try:
        from tools.cli import app
    except KeyboardInterrupt:
        sys.exit(EXIT_INTERRUPTED)
    app()
