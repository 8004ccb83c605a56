"""The rover's summary shows, per driven solution, the gap between Exudyn and the model on
the driven track (result.json's `verification.relative_difference`) and f3's turning part
of both."""

from __future__ import annotations

from sim.kinds.rover.kind import RoverKind


def test_the_driven_table_shows_the_gap_and_the_turning_part(flat) -> None:
    """relative_difference f1 +0.094, f2 -0.049, f3 -0.016 reads +9/-5/-2; turning parts
    168.4 J driven, 171.8 J model read 168/172."""
    v = {
        "reached": True,
        "ended": "reached the goal",
        "time": 38.0,
        "objectives": {"f1": 42.1, "f2": 13.2, "f3": 198.0, "f4": 36.6},
        "relative_difference": {"f1": 0.094, "f2": -0.049, "f3": -0.016, "f4": 0.0},
        "f3_parts": {"terrain": 29.6, "turning": 168.4},
        "quasi_static_f3_parts": {"terrain": 29.4, "turning": 171.8},
    }
    sol = {
        "stage": "refined",
        "objectives": {"f1": 37.8, "f2": 14.0, "f3": 232.0, "f4": 36.6},
        "verification": v,
    }
    result = {"scenario": "flat", "seed": 1, "solutions": [sol]}
    table = RoverKind(flat).summary(result)[-1]
    names = [c.name for c in table.columns]
    row = dict(zip(names, table.rows[0], strict=True))
    assert row["gap %"] == "+9/-5/-2"
    assert row["f3 turn"] == "168/172"
    assert row["f3"] == "232/198"
