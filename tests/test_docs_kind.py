"""The complete kind printed in docs/kinds.md works as printed: its files (each code block
after a `<!-- file: PATH -->` line) are extracted, registered or pip-installed, and go through
`cosim check`. So the page cannot drift from the code."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from sim.core import registry
from tools.kind_check import check_kind

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs" / "kinds.md"
FILE_BLOCK = re.compile(r"<!-- file: (\S+) -->\n```[a-z]*\n(.*?)\n```\n", re.S)
PIP_INSTALL = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps"]
PIP_INSTALL += ["--no-build-isolation", "--no-index"]  # offline: this environment's setuptools


def extract(target: Path) -> Path:
    """Write the page's marked files under `target`; returns the project folder."""
    files = FILE_BLOCK.findall(DOCS.read_text(encoding="utf-8"))
    for path, text in files:
        out = target / path
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text + "\n", encoding="utf-8")
    tops = {Path(p).parts[0] for p, _ in files}
    assert len(tops) == 1, tops
    return target / tops.pop()


def test_the_page_prints_a_whole_project_with_its_example_as_package_data(tmp_path):
    project = extract(tmp_path)
    names = {p.relative_to(project).as_posix() for p in project.rglob("*") if p.is_file()}
    package = "spring_kind"
    assert names == {
        "pyproject.toml",
        *(f"{package}/{n}" for n in ("__init__.py", "config.py", "kind.py", "example.yaml")),
    }
    meta = tomllib.loads((project / "pyproject.toml").read_text())
    assert meta["project"]["entry-points"]["cosim.kinds"] == {"spring": "spring_kind:SPEC"}
    assert meta["tool"]["setuptools"]["package-data"] == {package: ["*.yaml"]}


@pytest.fixture
def registered(tmp_path):
    """The page's kind known to this process through a `cosim.kinds` entry point, as an
    installed package would be (a dist-info folder on sys.path)."""
    project = extract(tmp_path / "src")
    meta = tomllib.loads((project / "pyproject.toml").read_text())
    points = meta["project"]["entry-points"]["cosim.kinds"]
    info = tmp_path / "site" / "spring_kind-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: spring-kind\nVersion: 0.1.0\n")
    lines = "".join(f"{k} = {v}\n" for k, v in points.items())
    (info / "entry_points.txt").write_text(f"[cosim.kinds]\n{lines}")
    added = [str(project), str(tmp_path / "site")]
    sys.path[:0] = added
    registry._plugins.cache_clear()
    registry.spec.cache_clear()
    yield project
    for entry in added:
        sys.path.remove(entry)
    for name in [m for m in sys.modules if m.split(".")[0] == "spring_kind"]:
        del sys.modules[name]
    registry._plugins.cache_clear()
    registry.spec.cache_clear()


def test_the_printed_kind_keeps_the_contract_without_a_run(registered):
    report = check_kind("spring", run=False)
    assert report.ok and not report.warnings, (report.problems, report.warnings)


def test_the_printed_kind_in_lock_step_has_valid_schemas_and_capped_costs(registered, tmp_path):
    text = (registered / "spring_kind" / "example.yaml").read_text()
    scenario = tmp_path / "lockstep.yaml"
    scenario.write_text(text + "controller: {kind: zenoh}\n")
    report = check_kind("spring", scenario, run=False)
    assert report.ok and not report.warnings, (report.problems, report.warnings)
    from sim.core.scenario import load_scenario

    config = load_scenario(scenario)
    assert config.lockstep().agent == "agent"
    assert {c.name for c in config.cost()} >= {"sim_steps", "control_steps", "lockstep_wait_s"}


@pytest.mark.slow
def test_the_printed_kind_installs_and_passes_cosim_check(tmp_path):
    project = extract(tmp_path / "src")
    site = tmp_path / "site"
    done = subprocess.run(
        [*PIP_INSTALL, "--target", str(site), str(project)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert (site / "spring_kind" / "example.yaml").is_file()  # shipped as package data
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(site)]))
    checked = subprocess.run(
        [sys.executable, "-m", "tools.cli", "check", "spring"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "kind 'spring' keeps the contract" in checked.stdout
    assert "ok: a recorded run, twice, and its replay" in checked.stdout
    assert "warning" not in checked.stderr
