"""Bad rover scenarios give located errors (file:line:col: field: message)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.core.scenario import ScenarioError, load_scenario, parse_scenario
from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.terrain import build_terrain
from tests.kinds.rover.rover_cases import FLAT, HILLY

BAD = [
    (
        "start outside",
        FLAT.replace("start: [2.0, 4.0]", "start: [-3.0, 4.0]"),
        "5:8: start",
        "outside the terrain",
    ),
    (
        "goal at the edge",
        FLAT.replace("goal: [10.0, 4.0]", "goal: [11.9, 4.0]"),
        "6:7: goal",
        "reach",
    ),
    (
        "start in a rock",
        HILLY.replace("start: [2.0, 2.0]", "start: [8.0, 8.5]"),
        "12:8: start",
        "inside rock rocks.fixed[0]",
    ),
    (
        "zero resolution",
        FLAT.replace("resolution: 0.25", "resolution: 0"),
        "4:42: terrain.resolution",
        "greater than 0",
    ),
    (
        "negative resolution",
        FLAT.replace("resolution: 0.25", "resolution: -1"),
        "4:42: terrain.resolution",
        "greater than 0",
    ),
    (
        "coarse grid",
        FLAT.replace("resolution: 0.25", "resolution: 2.0"),
        "4:42: terrain.resolution",
        "< 8",
    ),
    ("no size", FLAT.replace("size: [12.0, 8.0], ", ""), "4:10: terrain.size", "needed"),
    ("nan", FLAT.replace("goal: [10.0, 4.0]", "goal: [.nan, 4.0]"), "6:8: goal[0]", "finite"),
    (
        "inf",
        FLAT.replace("resolution: 0.25", "resolution: .inf"),
        "4:42: terrain.resolution",
        "finite",
    ),
    (
        "weights reversed",
        FLAT + "weights: {lower: [0, 0, 5, 0], upper: [10, 10, 1, 10]}\n",
        "8:48: weights.upper[2]",
        "above lower[2]",
    ),
    (
        "negative weight",
        FLAT + "weights: {lower: [0, -1, 0, 0]}\n",
        "8:22: weights.lower[1]",
        "negative",
    ),
    ("step too long", FLAT + "sim: {step: 0.005}\n", "8:13: sim.step", "explicit integration"),
    ("unknown key", FLAT + "colour: red\n", "8:1: colour", "unknown key"),
    ("repeated objective", FLAT + "objectives: [f1, f1]\n", "8:13: objectives", "repeat"),
    (
        "crossed range",
        FLAT.replace("resolution: 0.25}", "resolution: 0.25, hills: {count: 2, radius: [5, 1]}}"),
        "4:74: terrain.hills.radius",
        "above upper",
    ),
    (
        "file from text",
        FLAT.replace("size: [12.0, 8.0], ", "heightmap: {file: h.npy}, "),
        "4:29: terrain.heightmap.file",
        "scenario file on disk",
    ),
]


@pytest.mark.parametrize(("what", "text", "where", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_rover_scenario_is_located(what: str, text: str, where: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "s.yaml")
    lines = [str(i) for i in info.value.issues]
    assert any(line.startswith(f"s.yaml:{where}:") for line in lines), lines
    assert any(fragment.lower() in line.lower() for line in lines), lines


def _with_map(tmp_path: Path, file: str, extra: str = "") -> Path:
    text = FLAT.replace("size: [12.0, 8.0], ", f"heightmap: {{file: {file}, height_scale: 2.0}}, ")
    path = tmp_path / "s.yaml"
    path.write_text(text + extra)
    return path


@pytest.mark.parametrize(
    ("write", "fragment"),
    [
        (None, "no such file"),
        (lambda p: p.write_bytes(b"not numpy at all"), "cannot read"),
        (lambda p: np.save(p, np.zeros(50)), "2D numeric"),
        (lambda p: np.save(p, np.full((40, 60), np.nan)), "NaN"),
        (lambda p: np.save(p, np.zeros((4, 60))), "8.."),
    ],
    ids=["missing", "garbage", "1d", "nan", "tiny"],
)
def test_bad_heightmap_file_is_located(tmp_path: Path, write, fragment: str) -> None:
    if write is not None:
        write(tmp_path / "h.npy")
    with pytest.raises(ScenarioError) as info:
        load_scenario(_with_map(tmp_path, "h.npy"))
    issue = info.value.issues[0]
    assert (issue.line, issue.field) == (4, "terrain.heightmap.file"), str(issue)
    assert fragment.lower() in issue.message.lower(), str(issue)


def test_heightmap_outside_the_folder_is_refused(tmp_path: Path) -> None:
    sub = tmp_path / "scen"
    sub.mkdir()
    np.save(tmp_path / "h.npy", np.zeros((40, 60)))
    text = _with_map(tmp_path, "../h.npy").read_text()
    (sub / "s.yaml").write_text(text)
    with pytest.raises(ScenarioError, match="folder"):
        load_scenario(sub / "s.yaml")


def test_npy_heightmap_sets_extent_and_heights(tmp_path: Path) -> None:
    z = np.add.outer(np.arange(40) * 0.01, np.zeros(60))  # rises along y (rows)
    np.save(tmp_path / "h.npy", z)
    cfg = load_scenario(_with_map(tmp_path, "h.npy"))
    assert isinstance(cfg, RoverConfig)
    assert cfg.extent == pytest.approx((59 * 0.25, 39 * 0.25))
    t = build_terrain(cfg)
    assert t.heights[:, 0] == pytest.approx(2.0 * z[:, 0])  # height_scale 2


def test_png_heightmap_top_row_is_north(tmp_path: Path) -> None:
    from PIL import Image

    img = np.zeros((40, 60), np.uint8)
    img[0] = 255  # top row white
    Image.fromarray(img, mode="L").save(tmp_path / "h.png")
    cfg = load_scenario(_with_map(tmp_path, "h.png"))
    t = build_terrain(cfg)
    assert t.heights[-1].max() == pytest.approx(2.0) and t.heights[0].max() == 0.0


def test_size_with_a_file_is_an_error(tmp_path: Path) -> None:
    np.save(tmp_path / "h.npy", np.zeros((40, 60)))
    path = _with_map(tmp_path, "h.npy")
    path.write_text(path.read_text().replace("terrain: {", "terrain: {size: [5, 5], "))
    with pytest.raises(ScenarioError, match=r"terrain\.size"):
        load_scenario(path)


def test_shipped_rover_scenarios_validate() -> None:
    root = Path(__file__).resolve().parents[3] / "scenarios"
    for name in ("rover_hills.yaml", "rover_craters.yaml"):
        cfg = load_scenario(root / name)
        assert isinstance(cfg, RoverConfig) and cfg.objectives == ["f1", "f2", "f3", "f4"]


def test_validating_a_rover_scenario_imports_neither_exudyn_nor_casadi() -> None:
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[3]
    code = (
        "import sys; from sim.core.scenario import load_scenario; "
        f"load_scenario({str(root / 'scenarios' / 'rover_craters.yaml')!r}); "
        "assert 'exudyn' not in sys.modules and 'casadi' not in sys.modules, 'heavy import'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)
