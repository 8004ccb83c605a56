"""The biped schema through `sim.scenario.parse_scenario`: defaults, the shipped scenarios, and
bad inputs that must come back as located errors (file:line:col: field: message)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.core.scenario import ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[3]
BIPED = sorted((ROOT / "scenarios").glob("biped_*.yaml"))


def test_defaults_are_a_child_sized_robot() -> None:
    cfg = parse_scenario("name: t\nkind: biped\n")
    assert 20 < cfg.robot.total_mass < 30
    assert cfg.robot.foot.l_af > cfg.robot.foot.l_ab > 0
    assert cfg.terrain.type == "flat"


@pytest.mark.parametrize("path", BIPED, ids=[p.stem for p in BIPED])
def test_shipped_scenarios_load(path: Path) -> None:
    cfg = load_scenario(path)
    assert cfg.kind in ("biped", "biped_walk")


def test_the_four_terrain_scenarios_exist() -> None:
    names = {p.stem for p in BIPED}
    assert {"biped_flat", "biped_slope", "biped_stairs", "biped_turn"} <= names


BAD = [
    (
        "step longer than the legs reach",
        "name: t\nkind: biped\ngait:\n  step_length: 1.3\n",
        "4:16: gait.step_length",
        "these reach",
    ),
    (
        "a foot smaller than zero",
        "name: t\nkind: biped\nrobot:\n  foot:\n    l_af: -0.05\n",
        "5:11: robot.foot.l_af",
        "greater than 0",
    ),
    (
        "a slope the feet slide on",
        "name: t\nkind: biped\nterrain:\n  type: slope\n  angle: 0.5\n  mu: 0.4\n",
        "5:10: terrain.angle",
        "slide",
    ),
    (
        "a tread shorter than the foot",
        "name: t\nkind: biped\nterrain: {type: stairs, height: 0.03}\ngait:\n  step_length: 0.15\n",
        "5:16: gait.step_length",
        "tread",
    ),
    (
        "turning on stairs",
        "name: t\nkind: biped\nterrain: {type: stairs, height: 0.03}\n"
        "gait: {step_length: 0.25, turn: 0.1}\n",
        "gait.turn",
        "flat ground",
    ),
    (
        "even dense factor",
        "name: t\nkind: biped\ngait:\n  dense_factor: 2\n",
        "gait.dense_factor",
        "odd",
    ),
    (
        "unknown key",
        "name: t\nkind: biped\ngait:\n  stride: 0.2\n",
        "4:3: gait.stride",
        "unknown key",
    ),
]


@pytest.mark.parametrize(("what", "text", "where", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_inputs_are_located_errors(what: str, text: str, where: str, fragment: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "bad.yaml")
    message = str(err.value)
    assert where in message, message
    assert fragment in message, message
    assert message.startswith("bad.yaml:")
