"""What a new user hits at the command line: files that are not recordings, truncated
recordings, runs that cannot be verified, options typed wrong, folders and routers that are
not there. Each ends with a one-line `error:` (exit 2) or a warning, never a traceback."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.zenoh_session import free_port
from tools.runner import RunOptions, run_scenario

pytestmark = pytest.mark.xdist_group("test_cli_errors_user")  # one worker: module fixtures once

ROOT = Path(__file__).resolve().parents[2]
TINY = ["ga.population=12", "ga.generations=4", "refine.solutions=1", "verify.solutions=1"]


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tools.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )


def refused(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "run"
    options = RunOptions(out=out, overrides=TINY, plots=False)
    run_scenario(ROOT / "scenarios/grasp_form_rectangle.yaml", options)
    return out


@pytest.mark.slow
def test_a_file_that_is_not_an_mcap_is_refused(run_dir: Path) -> None:
    for command in ("inspect", "replay"):
        refused(cosim(command, str(run_dir / "result.json")), "not an MCAP file")


@pytest.mark.slow
def test_a_replay_into_a_missing_folder_or_onto_a_folder_is_a_one_line_error(
    run_dir: Path, tmp_path: Path
) -> None:
    missing = tmp_path / "missing_dir" / "x.rrd"
    refused(cosim("replay", str(run_dir), "--out", str(missing)), "does not exist")
    refused(cosim("replay", str(run_dir), "--out", str(tmp_path)), "is a folder")
    assert not missing.parent.exists()


@pytest.mark.slow
def test_a_truncated_recording_replays_what_it_holds_with_a_warning(
    run_dir: Path, tmp_path: Path
) -> None:
    data = (run_dir / "recording.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # as a SIGKILL leaves it
    rrd = tmp_path / "cut.rrd"
    proc = cosim("replay", str(cut), "--out", str(rrd))
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    warning = proc.stderr.strip().splitlines()[0]
    assert warning.startswith(f"warning: {cut} is truncated") and "frames it holds" in warning
    held = int(warning.split("replaying the ")[1].split()[0])
    assert held > 0 and f"replayed {held} frames" in proc.stdout
    assert sum(c.num_rows for c in RrdReader(str(rrd)).stream()) > 0
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(data[:40])  # killed before the first chunk reached the disk
    refused(cosim("replay", str(empty)), "holds no complete frame")


@pytest.mark.slow
@pytest.mark.parametrize("status", ["interrupted", "failed"])
def test_verify_refuses_runs_that_did_not_complete(
    run_dir: Path, tmp_path: Path, status: str
) -> None:
    copy = tmp_path / "run.partial"
    shutil.copytree(run_dir, copy)
    result = json.loads((copy / "result.json").read_text())
    (copy / "result.json").write_text(json.dumps(result | {"status": status}))
    refused(cosim("replay", str(copy), "--verify"), f"the run ended {status!r}")
    refused(cosim("replay", str(copy / "recording.mcap"), "--verify"), status)


@pytest.mark.slow
def test_verify_refuses_a_truncated_recording_and_shows_progress_on_a_good_one(
    run_dir: Path, tmp_path: Path
) -> None:
    data = (run_dir / "recording.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    refused(cosim("replay", str(cut), "--verify"), "truncated")
    ok = cosim("replay", str(run_dir), "--verify")
    assert ok.returncode == 0, ok.stderr
    assert "identical" in ok.stdout
    assert "re-running grasp_form_rectangle" in ok.stderr
    for stage in ("ga 0/4", "refine 1/1", "verify 1/1"):
        assert stage in ok.stderr, ok.stderr


@pytest.mark.slow
def test_errors_name_the_option_the_user_typed() -> None:
    proc = cosim("run", "scenarios/grasp_form_rectangle.yaml", "--seed", "-3")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("--seed -3: seed: Input should be greater than or equal to 0")


@pytest.mark.slow
def test_a_non_finite_tolerance_stops_the_run_before_it_starts(tmp_path: Path) -> None:
    text = (ROOT / "scenarios/grasp_form_rectangle.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("verify:\n", "verify:\n  disp_tol: .inf\n"))
    assert "disp_tol: .inf" in bad.read_text()
    out = tmp_path / "run"
    proc = cosim("run", str(bad), "--out", str(out))
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip().splitlines()[0]
    assert (
        line.startswith(f"{bad}:") and "verify.disp_tol: must be a finite number, not .inf" in line
    )
    assert not out.exists() and not out.with_name("run.partial").exists()


def test_list_of_a_folder_that_does_not_exist(tmp_path: Path) -> None:
    refused(cosim("list", str(tmp_path / "nope")), f"folder {tmp_path / 'nope'} does not exist")


@pytest.mark.slow
def test_connection_errors_carry_no_rust_source_paths(tmp_path: Path) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there
    line = refused(
        cosim("record", "--connect", endpoint, "--out", str(tmp_path / "bag.mcap")),
        f"could not connect to a Zenoh router at {endpoint}",
    )
    assert ".rs:" not in line and ".cargo" not in line
