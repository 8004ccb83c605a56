"""The weight table's normalisation (issue 21): hand-worked cases."""

from __future__ import annotations

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.rover.problem import RoverProblem
from tools.bench.rover_weights import force_magnitudes, normalised_weights, order_holds

FLAT = """
name: flat
kind: rover
seed: 1
terrain: {size: [20.0, 20.0], resolution: 0.5}
start: [4.0, 10.0]
goal: [16.0, 10.0]
planner: {zeta: 2.0}
"""


def test_normalised_weights_hand_worked() -> None:
    # w * m = (2, 0.5, 2, 1), sum 5.5
    w = np.array([2.0, 1.0, 1.0, 4.0])
    m = np.array([1.0, 0.5, 2.0, 0.25])
    got = normalised_weights(w, m)
    assert got == pytest.approx([2 / 5.5, 0.5 / 5.5, 2 / 5.5, 1 / 5.5])
    # the weights' overall scale does not matter (the path follows F / |F|)
    assert normalised_weights(10 * w, m) == pytest.approx(got)
    assert normalised_weights(w, np.zeros(4)) == pytest.approx([0, 0, 0, 0])


def test_order_holds_hand_worked() -> None:
    assert order_holds({"w1": 4.0, "w4": 3.0, "w2": 2.0, "w3": 1.0}) == {
        "full": True,
        "top_two": True,
    }
    assert order_holds({"w1": 4.0, "w4": 3.0, "w2": 1.0, "w3": 2.0}) == {
        "full": False,
        "top_two": True,
    }
    assert order_holds({"w1": 4.0, "w4": 1.0, "w2": 2.0, "w3": 0.0})["top_two"] is False


def test_force_magnitudes_flat_no_rocks() -> None:
    """Flat ground without rocks: only the conic pull, of size zeta, acts."""
    problem = RoverProblem(parse_scenario(FLAT, "flat"))
    path = np.column_stack([np.linspace(4.0, 16.0, 13), np.full(13, 10.0)])
    mags = force_magnitudes(problem.field, path)
    assert mags == pytest.approx([2.0, 0.0, 0.0, 0.0], abs=1e-9)
    assert normalised_weights(np.array([1.0, 5.0, 5.0, 5.0]), mags) == pytest.approx([1, 0, 0, 0])
