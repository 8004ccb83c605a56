"""Small rover scenarios for the tests (tiny terrains and budgets)."""

from __future__ import annotations

from sim.core.scenario import parse_scenario
from sim.kinds.rover.config import RoverConfig

FLAT = """\
name: flat
kind: rover
seed: 1
terrain: {size: [12.0, 8.0], resolution: 0.25}
start: [2.0, 4.0]
goal: [10.0, 4.0]
ga: {population: 8, generations: 3}
"""

HILLY = """\
name: hilly
kind: rover
seed: 5
terrain:
  size: [16.0, 16.0]
  resolution: 0.25
  hills: {count: 4, size: [0.4, 1.0], radius: [2.0, 3.5]}
  roughness: {amplitude: 0.02, wavelength: 0.8}
rocks:
  fixed: [{center: [8.0, 8.6], radius: 0.6}]
  random: {count: 1, radius: [0.3, 0.5]}
start: [2.0, 2.0]
goal: [14.0, 14.0]
ga: {population: 12, generations: 4}
"""


def rover(text: str, **overrides: str) -> RoverConfig:
    cfg = parse_scenario(text, "test.yaml", [f"{k}={v}" for k, v in overrides.items()])
    assert isinstance(cfg, RoverConfig)
    return cfg
