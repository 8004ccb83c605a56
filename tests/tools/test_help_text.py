"""Help and tables as a new user reads them: no `<bool>` beside flags in any command's
--help, and `cosim status RUN`'s run folder whole at 80 columns (wrapped, not cut)."""

from __future__ import annotations

import pytest
import typer
from rich.console import Console
from typer.testing import CliRunner

from tools import cli

COMMANDS = sorted(typer.main.get_command(cli.app).commands)


@pytest.mark.parametrize("command", ["", *COMMANDS])
def test_no_bool_type_beside_flags_in_help(command):
    args = [command, "--help"] if command else ["--help"]
    res = CliRunner().invoke(cli.app, args, env={"COLUMNS": "100"})
    assert res.exit_code == 0, res.output
    assert "--help" in res.output and "<bool>" not in res.output
    if command in ("run", "sweep"):  # options with values keep their type
        assert "<int>" in res.output or "<path>" in res.output


def test_status_run_dir_is_whole_at_80_columns():
    path = "/home/someone/projects/cosim/runs/grasp_form_rectangle-20261218T154400Z-s1-abcdef"
    console = Console(width=80, record=True, color_system=None)
    console.print(cli._status_table("grasp-s1", {"state": "ok", "run_dir": path}))
    text = console.export_text()
    assert max(len(line) for line in text.splitlines()) <= 80
    rows = [[c.strip() for c in ln.split("│")[1:3]] for ln in text.splitlines() if "│" in ln]
    start = [k for k, _ in rows].index("run_dir")
    cells = [rows[start][1]]
    cells += [v for k, v in rows[start + 1 :] if not k]  # its continuation lines
    assert "".join(cells) == path
