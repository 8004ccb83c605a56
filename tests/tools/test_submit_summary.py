"""`cosim submit --wait` ends as `cosim run` does: the kind's summary tables, then the
verdict last (from the result.json the server sends with a finished run's status)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bridge.zenoh_ctl import run_status
from tests.tools.test_cli_control import cosim, scenario, server  # noqa: F401 (a fixture)


@pytest.mark.slow
def test_submit_wait_prints_the_summary_and_the_verdict_last(server, tmp_path: Path) -> None:  # noqa: F811
    endpoint, session, runs = server
    done = cosim(
        "submit", str(scenario(tmp_path, 5)), "--connect", endpoint, "--wait",
        "--set", "verify.solutions=1",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    run_id = done.stdout.splitlines()[0].strip()
    result = json.loads((runs / run_id / "result.json").read_text())
    assert run_status(session, run_id)["result"] == result  # the server sends it
    text = " ".join(done.stdout.split())
    assert "grasp_form_rectangle (seed 1)" in text  # the kind's summary table
    assert f"run {run_id} ok: run folder" in text
    lines = [ln for ln in done.stdout.splitlines() if ln.strip()]
    verdict = [i for i, ln in enumerate(lines) if ln.startswith("verdict:")]
    assert (
        verdict and lines[verdict[0]].startswith("verdict: passed") == result["verdict"]["passed"]
    )
    assert all(ln.startswith("  ") for ln in lines[verdict[0] + 1 :])  # nothing after it
