"""The console script turns a Ctrl-C during the CLI's imports into a quiet exit 130."""

from __future__ import annotations

import sys

import pytest

from tools import entry


class _CtrlCOnImport:
    """A meta-path finder that raises KeyboardInterrupt when `tools.cli` is imported, as a
    Ctrl-C in the first second of `cosim run` does."""

    def find_spec(self, name, path=None, target=None):
        if name == "tools.cli":
            raise KeyboardInterrupt
        return None


def test_ctrl_c_while_the_cli_imports_is_a_quiet_130(monkeypatch, capsys) -> None:
    monkeypatch.delitem(sys.modules, "tools.cli", raising=False)
    monkeypatch.setattr(sys, "meta_path", [_CtrlCOnImport(), *sys.meta_path])
    with pytest.raises(SystemExit) as done:
        entry.main()
    assert done.value.code == 130
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
