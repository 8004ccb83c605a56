"""Bad scenarios: every one names file, line, column and field, and never a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sim.core.scenario import ScenarioError, load_scenario, parse_scenario

GOOD = """\
name: t
kind: grasp
seed: 1
object:
  shape: rectangle
  width: 0.2
  height: 0.1
closure: form
boundary_points: 32
ga:
  population: 20
  generations: 5
"""

# (description, scenario text, expected "line:col: field", message fragment)
BAD = [
    ("yaml syntax", "name: t\nkind: grasp\nobject: [1, 2\n", "4:1: <yaml>", "expected"),
    ("tab indentation", "name: t\n\tkind: grasp\n", "2:1: <yaml>", "tab"),
    ("not a mapping", "- a\n- b\n", "1:1: <root>", "mapping"),
    (
        "unknown kind",
        GOOD.replace("kind: grasp", "kind: grsap"),
        "2:7: kind",
        "did you mean 'grasp'",
    ),
    ("missing kind", GOOD.replace("kind: grasp\n", ""), "1:1: kind", "required"),
    ("unknown key", GOOD + "colour: red\n", "13:1: colour", "unknown key"),
    (
        "unknown nested key",
        GOOD.replace("  generations: 5", "  generation: 5"),
        "12:3: ga.generation",
        "unknown key",
    ),
    (
        "wrong type",
        GOOD.replace("population: 20", "population: many"),
        "11:15: ga.population",
        "valid integer",
    ),
    (
        "out of range",
        GOOD.replace("boundary_points: 32", "boundary_points: 3"),
        "9:18: boundary_points",
        "greater than or equal to 8",
    ),
    (
        "negative size",
        GOOD.replace("width: 0.2", "width: -0.2"),
        "6:10: object.width",
        "greater than 0",
    ),
    (
        "unknown shape",
        GOOD.replace("shape: rectangle", "shape: circle"),
        "5:3: object",
        "does not match",
    ),
    ("missing field", GOOD.replace("closure: form\n", ""), "1:1: closure", "required"),
    ("bad enum", GOOD.replace("closure: form", "closure: magic"), "8:10: closure", "'form'"),
    (
        "clockwise polygon",
        GOOD.replace(
            "  shape: rectangle\n  width: 0.2\n  height: 0.1",
            "  shape: polygon\n  vertices: [[0, 0], [0, 1], [1, 1], [1, 0]]",
        ),
        "6:13: object.vertices",
        "clockwise",
    ),
    (
        "self-intersecting polygon",
        GOOD.replace(
            "  shape: rectangle\n  width: 0.2\n  height: 0.1",
            "  shape: polygon\n  vertices: [[0, 0], [1, 1], [1, 0], [0, 1]]",
        ),
        "6:13: object.vertices",
        "self-intersecting",
    ),
    (
        "zero-area polygon",
        GOOD.replace(
            "  shape: rectangle\n  width: 0.2\n  height: 0.1",
            "  shape: polygon\n  vertices: [[0, 0], [1, 1], [2, 2]]",
        ),
        "6:13: object.vertices",
        "zero area",
    ),
    (
        "two-vertex polygon",
        GOOD.replace(
            "  shape: rectangle\n  width: 0.2\n  height: 0.1",
            "  shape: polygon\n  vertices: [[0, 0], [1, 1]]",
        ),
        "6:13: object.vertices",
        "at least 3",
    ),
    (
        "star inner >= outer",
        GOOD.replace(
            "  shape: rectangle\n  width: 0.2\n  height: 0.1",
            "  shape: star\n  points: 5\n  r_outer: 0.1\n  r_inner: 0.2",
        ),
        "8:12: object.r_inner",
        "smaller",
    ),
    (
        "impossible budget",
        GOOD.replace("population: 20\n  generations: 5", "population: 5000\n  generations: 5000"),
        "12:16: ga.generations",
        "budget",
    ),
    ("form with friction", GOOD + "mu: 0.5\n", "13:5: mu", "frictionless"),
    (
        "force without friction",
        GOOD.replace("closure: form", "closure: force"),
        "1:1: mu",
        "friction",
    ),
    ("too few fingers", GOOD + "fingers: 3\n", "13:10: fingers", "at least 4"),
    ("fingers do not fit", GOOD + "min_spacing: 0.5\n", "13:14: min_spacing", "do not fit"),
    (
        "fingertips too big for the edges",
        GOOD + "finger_radius: 0.08\n",
        "13:16: finger_radius",
        "too little of the edges",
    ),
    ("bad seed", GOOD.replace("seed: 1", "seed: -4"), "3:7: seed", "greater than or equal"),
    ("bad name", GOOD.replace("name: t", "name: ../etc"), "1:7: name", "pattern"),
    (
        "yaml tag",
        GOOD.replace("name: t", "name: !!python/object:os.system ls"),
        "1:7: <yaml>",
        "constructor",
    ),
]


@pytest.mark.parametrize(("what", "text", "where", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_is_located(what: str, text: str, where: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "s.yaml")
    lines = [str(i) for i in info.value.issues]
    assert any(line.startswith(f"s.yaml:{where}:") for line in lines), lines
    assert any(fragment.lower() in line.lower() for line in lines), lines


def test_good_scenario_fills_defaults() -> None:
    cfg = parse_scenario(GOOD, "s.yaml")
    assert cfg.finger_count == 4
    assert cfg.refine.solutions == 4
    assert cfg.spacing > 0


def test_override_is_validated_and_blamed() -> None:
    cfg = parse_scenario(GOOD, "s.yaml", ["ga.population=30", "object.width=0.3"])
    assert cfg.ga.population == 30 and cfg.object.width == 0.3
    with pytest.raises(ScenarioError) as info:
        parse_scenario(GOOD, "s.yaml", ["ga.population=-1"])
    assert str(info.value.issues[0]).startswith("--set ga.population=-1: ga.population:")
    with pytest.raises(ScenarioError):
        parse_scenario(GOOD, "s.yaml", ["nonsense"])
    with pytest.raises(ScenarioError) as info:
        parse_scenario(GOOD, "s.yaml", ["ga.typo=3"])
    assert "unknown key" in str(info.value)


def test_oversized_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="larger than"):
        parse_scenario(GOOD + "#" * 300_000, "s.yaml")
    with pytest.raises(ScenarioError, match="No such file"):
        load_scenario(tmp_path / "nope.yaml")


@pytest.mark.slow
def test_cli_validate_exit_code_and_no_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.replace("population: 20", "population: many"))
    good = tmp_path / "good.yaml"
    good.write_text(GOOD)
    cmd = [sys.executable, "-m", "tools.cli", "validate", str(good), str(bad)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert f"{bad}:11:15: ga.population:" in proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "good.yaml: ok" in proc.stdout
    run = subprocess.run(
        [sys.executable, "-m", "tools.cli", "run", str(bad)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 2 and "Traceback" not in run.stderr


def test_validate_does_not_import_exudyn(tmp_path: Path) -> None:
    f = tmp_path / "g.yaml"
    f.write_text(GOOD)
    code = (
        "import sys; from sim.core.scenario import load_scenario; "
        f"load_scenario({str(f)!r}); "
        "assert 'exudyn' not in sys.modules and 'casadi' not in sys.modules, 'heavy import'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)
