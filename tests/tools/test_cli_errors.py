"""Every CLI command's errors: a missing file, a file that is not an MCAP, a bad option.
Each exits 2 with an error line (or, for scenario files, the located issue) and no
traceback. Run in-process through typer's runner (the real app, its real code paths), plus a
few real processes to see what a user sees."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tools.cli import app

pytestmark = pytest.mark.xdist_group("test_cli_errors")  # one worker: module fixtures once

ROOT = Path(__file__).resolve().parents[2]
RECT = str(ROOT / "scenarios" / "grasp_form_rectangle.yaml")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    (d / "junk.mcap").write_bytes(b"this is not an MCAP file at all")
    (d / "empty.mcap").write_bytes(b"")
    (d / "run").mkdir()  # a folder without a recording
    (d / "bad.yaml").write_text("name: t\nkind: grasp\nobject: [1, 2\n")
    return d


def invoke(*args: str):
    result = CliRunner().invoke(app, list(args))
    # a clean exit (typer.Exit / click's usage exit), never an exception escaping
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"{args}: {type(result.exception).__name__}: {result.exception}"
    )
    assert "Traceback" not in result.output + result.stderr, args
    return result


def missing(d: Path) -> str:
    return str(d / "no-such-file")


CASES = {
    # command: (args given the fixture folder, what stderr must say)
    "list missing folder": (lambda d: ["list", missing(d)], "does not exist"),
    "list folder without scenarios": (lambda d: ["list", str(d / "run")], "error: no scenario"),
    "inspect missing": (lambda d: ["inspect", missing(d)], "error: no MCAP recording at"),
    "inspect folder without recording": (
        lambda d: ["inspect", str(d / "run")],
        "error: no MCAP recording at",
    ),
    "inspect not an MCAP": (lambda d: ["inspect", str(d / "junk.mcap")], "is not an MCAP file"),
    "replay missing": (lambda d: ["replay", missing(d)], "error: no MCAP recording at"),
    "replay not an MCAP": (lambda d: ["replay", str(d / "junk.mcap")], "is not an MCAP file"),
    "replay --verify not an MCAP": (
        lambda d: ["replay", str(d / "junk.mcap"), "--verify"],
        "is not an MCAP file",
    ),
    "replay --to zenoh not an MCAP": (
        lambda d: ["replay", str(d / "junk.mcap"), "--to", "zenoh"],
        "is not an MCAP file",
    ),
    "replay bad --to": (
        lambda d: ["replay", str(ROOT / "docs"), "--to", "nowhere"],
        "error: no MCAP recording",
    ),
    "record out folder missing": (
        lambda d: ["record", "--out", str(d / "no" / "x.mcap")],
        "error: --out",
    ),
    "view out folder missing": (
        lambda d: ["view", "--save", str(d / "no" / "x.rrd")],
        "error: --save",
    ),
    "view two outputs": (
        lambda d: ["view", "--save", str(d / "v.rrd"), "--spawn"],
        "error: give exactly one of",
    ),
    "view bad key": (lambda d: ["view", "a//b", "--save", str(d / "v.rrd")], "error: 'a//b'"),
    "record bad key": (lambda d: ["record", "x/*/$", "--out", str(d / "r.mcap")], "error: "),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_command_errors_exit_2_with_an_error_line(case: str, files: Path) -> None:
    make, says = CASES[case]
    result = invoke(*make(files))
    assert result.exit_code == 2, (case, result.stdout, result.stderr)
    assert says in result.stderr, (case, result.stderr)
    assert any(line.startswith("error:") for line in result.stderr.splitlines()), result.stderr


def test_replay_with_a_bad_to_on_a_real_recording(tmp_path: Path) -> None:
    from bridge.mcap_sink import McapSink
    from tools import synthetic

    path = tmp_path / "r.mcap"
    with McapSink(path, metadata={}) as sink:
        sink.write(synthetic.state(0))
    result = invoke("replay", str(path), "--to", "nowhere")
    assert result.exit_code == 2
    assert result.stderr.startswith("error: --to nowhere: use 'rerun' or 'zenoh'")


SCENARIO_CASES = {
    "validate missing": (lambda d: ["validate", missing(d)], ":1:1: <file>: No such file"),
    "validate broken": (lambda d: ["validate", str(d / "bad.yaml")], ":4:1: <yaml>:"),
    "run missing": (lambda d: ["run", missing(d)], ":1:1: <file>: No such file"),
    "run broken": (lambda d: ["run", str(d / "bad.yaml")], ":4:1: <yaml>:"),
    "run bad override": (
        lambda d: ["run", RECT, "--set", "ga.population=many", "--out", str(d / "o1")],
        "--set ga.population=many: ga.population:",
    ),
    "run override without =": (
        lambda d: ["run", RECT, "--set", "nonsense", "--out", str(d / "o2")],
        "expected a.b=value",
    ),
}


@pytest.mark.parametrize("case", SCENARIO_CASES, ids=list(SCENARIO_CASES))
def test_scenario_errors_exit_2_with_the_located_issue(case: str, files: Path) -> None:
    """Scenario problems are reported as FILE:LINE:COL: field: message (documented)."""
    make, says = SCENARIO_CASES[case]
    result = invoke(*make(files))
    assert result.exit_code == 2, (case, result.stderr)
    assert says in result.stderr, (case, result.stderr)
    assert not (files / "o1").exists() and not (files / "o2").exists()


def test_run_refuses_an_existing_out_folder(tmp_path: Path) -> None:
    (tmp_path / "taken").mkdir()
    result = invoke("run", RECT, "--out", str(tmp_path / "taken"))
    assert result.exit_code == 2 and result.stderr.startswith("error: --out ")
    assert "already exists" in result.stderr


def test_record_refuses_an_existing_file(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_bytes(b"")
    result = invoke("record", "--out", str(tmp_path / "x.mcap"))
    assert result.exit_code == 2 and "already exists" in result.stderr


BAD_OPTIONS = [
    ["run", RECT, "--bogus"],
    ["run", RECT, "--seed", "abc"],
    ["run"],  # missing argument
    ["validate"],
    ["inspect"],
    ["inspect", "a", "b"],
    ["replay", "x.mcap", "--speed", "0"],
    ["replay", "x.mcap", "--speed", "fast"],
    ["serve", "--max-runs", "abc"],
    ["serve", "--bogus"],
    ["record", "--bogus"],
    ["view", "--bogus"],
    ["list", "--bogus"],
    ["no-such-command"],
]


@pytest.mark.parametrize("args", BAD_OPTIONS, ids=[" ".join(a[:1] + a[2:]) for a in BAD_OPTIONS])
def test_bad_options_are_usage_errors(args: list[str]) -> None:
    """click's usage errors: exit 2, the usage line and an Error box naming the problem."""
    result = invoke(*args)
    assert result.exit_code == 2, (args, result.stderr)
    assert "Usage: " in result.stderr and "Error" in result.stderr, result.stderr


@pytest.mark.slow
def test_a_real_process_shows_no_traceback(tmp_path: Path) -> None:
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"junk")
    for args in (["replay", str(junk)], ["run", RECT, "--bogus"], ["inspect", str(junk)]):
        done = subprocess.run(
            [sys.executable, "-m", "tools.cli", *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=120,
        )
        assert done.returncode == 2, (args, done.stderr)
        assert "Traceback" not in done.stderr + done.stdout
        assert "error" in done.stderr.lower()
