"""Fixtures of the rover tests (scenario texts in rover_cases.py)."""

from __future__ import annotations

import pytest

from sim.kinds.rover.config import RoverConfig
from tests.kinds.rover.rover_cases import FLAT, HILLY, rover


@pytest.fixture
def flat() -> RoverConfig:
    return rover(FLAT)


@pytest.fixture
def hilly() -> RoverConfig:
    return rover(HILLY)
