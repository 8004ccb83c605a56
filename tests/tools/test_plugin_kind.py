"""A kind from another package: `tests/fixtures/toy_kind` (its own pyproject.toml declaring a
`cosim.kinds` entry point) is pip-installed into a temporary folder and run end to end by the
real CLI, with MCAP, Rerun and a Zenoh stream, then replayed with --verify. No file of cosim
knows it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.mcap_read import read_frames
from bridge.replay import frames_equal
from bridge.zenoh_record import ZenohRecorder
from bridge.zenoh_session import open_client
from tests.conftest import wait_until

pytestmark = pytest.mark.xdist_group("test_plugin_kind")  # one worker: module fixtures once

ROOT = Path(__file__).resolve().parents[2]
TOY = ROOT / "tests" / "fixtures" / "toy_kind"
# a real install, offline: the build backend is the setuptools of this environment
PIP_INSTALL = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps"]
PIP_INSTALL += ["--no-build-isolation", "--no-index"]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [*PIP_INSTALL, "--target", str(target), str(TOY)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert (target / "toy_kind" / "example.yaml").is_file()
    return target


def cosim(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run(
        [sys.executable, "-m", "tools.cli", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_no_file_of_cosim_names_the_toy_kind():
    for package in ("sim", "optim", "bridge", "tools"):
        for path in (ROOT / package).rglob("*.py"):
            assert "toy" not in path.read_text(encoding="utf-8"), path


@pytest.mark.slow
def test_the_installed_kind_is_listed_and_keeps_the_contract(site, tmp_path):
    listed = cosim(site, "kinds", cwd=ROOT)
    assert listed.returncode == 0 and "toy" in listed.stdout and "plug-in" in listed.stdout
    checked = cosim(site, "check", "toy", cwd=ROOT)
    assert checked.returncode == 0, checked.stderr
    assert "kind 'toy' keeps the contract" in checked.stdout


@pytest.mark.slow
def test_the_installed_kind_runs_end_to_end_and_replays_identically(site, router, tmp_path):
    scenario = tmp_path / "toy.yaml"
    scenario.write_text((site / "toy_kind" / "example.yaml").read_text())
    listener = open_client(router.endpoint)
    probe = open_client(router.endpoint)
    try:
        recorder = ZenohRecorder(listener.session, tmp_path / "zenoh.mcap")
        # the recorder's subscription has reached the router once another session sees it
        seen = probe.session.declare_publisher("cosim/probe/state")
        assert wait_until(lambda: seen.matching_status.matching)
        run = cosim(
            site,
            "run",
            str(scenario),
            "--out",
            str(tmp_path / "run"),
            "--zenoh",
            router.endpoint,
            cwd=tmp_path,
        )
        assert run.returncode == 0, run.stderr
        own = list(read_frames(tmp_path / "run" / "recording.mcap"))
        assert wait_until(lambda: recorder.frames == len(own))
        recorder.close()
    finally:
        listener.close()
        probe.close()
    assert "spring-dampers checked" in run.stdout
    topics = {f.topic for f in own}
    assert {"/toy/state", "/tf", "/scene", "/views", "/optim/generation"} <= topics
    streamed = list(read_frames(tmp_path / "zenoh.mcap"))
    for topic in topics:
        mine = [f for f in own if f.topic == topic]
        assert frames_equal(mine, [f for f in streamed if f.topic == topic]) is None, topic
    # the plug-in's 3D scene reached Rerun as 3D archetypes, moving with its frame
    entities = {c.entity_path for c in RrdReader(tmp_path / "run" / "recording.rrd").stream()}
    assert {"/world/mass/body/cubes", "/world/mass"} <= entities
    verify = cosim(site, "replay", str(tmp_path / "run"), "--verify", cwd=tmp_path)
    assert verify.returncode == 0, verify.stderr
    assert "identical" in verify.stdout
