"""The swing travel limit of the footstep planner (`footsteps.max_travel`): the step after a
long step forced over a crack is shortened so that the swing foot, which leaves from one step
behind the stance foot, travels at most `max_travel` (the last length plus this one)."""

from __future__ import annotations

import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped.walk import footsteps as fs
from sim.kinds.biped.walk import terrain as walk_terrain
from sim.kinds.biped.walk.config import FootstepConfig

CRACK_X = 1.1


def _crack_walk(extra: str) -> list[float]:
    """Step lengths of a straight walk east from (0.5, 1) to (2, 1) over a crack (2 cm wide,
    0.4 m deep) across the walk at x = 1.1."""
    cfg = parse_scenario(
        "name: t\nkind: biped_walk\nterrain:\n  size: [3.0, 2.0]\n  resolution: 0.02\n"
        "  ditches:\n    - {points: [[1.1, 0.0], [1.1, 2.0]], width: [0.02, 0.02], "
        "depth: [0.4, 0.4], wall: [0.02, 0.02]}\n"
        "start: [0.5, 1.0]\ngoal: [2.0, 1.0]\n"
        f"footsteps: {{goal_tol: 0.05, max_step: 0.28{extra}}}\n"
    )
    g = walk_terrain.build(cfg)
    path = np.column_stack([np.linspace(0.5, 2.0, 76), np.full(76, 1.0)])
    plan = fs.plan_footsteps(g, cfg, path)
    crossing = [
        s.index for s in plan.steps if (s.stance[0] - CRACK_X) * (s.landing[0] - CRACK_X) < 0
    ]
    assert len(crossing) == 1  # the crack is crossed by one (the long) step
    assert plan.steps[crossing[0]].length == pytest.approx(0.25)
    return [round(s.length, 2) for s in plan.steps]


def test_the_step_after_the_crack_is_short_within_the_travel_limit() -> None:
    """By hand: 0.16, 0.16, then 0.13 (its toe stops short of the crack), 0.25 over it (the
    shortest whose heel clears it); the next is the longest within 0.34 - 0.25 = 0.09 m (not
    0.19, which max_change alone allows), then it grows by max_change (0.06) to 0.15 and
    back to the nominal 0.16."""
    lengths = _crack_walk(", max_travel: 0.34")
    assert lengths[:7] == pytest.approx([0.16, 0.16, 0.13, 0.25, 0.09, 0.15, 0.16])
    travel = np.add(lengths[1:], lengths[:-1])
    # only the forced step over the crack itself (after 0.13) exceeds the limit
    assert list(np.flatnonzero(travel > 0.34 + 1e-9)) == [2]


def test_without_the_limit_the_step_after_the_crack_stays_long() -> None:
    """The same walk with no `max_travel`: only max_change holds the step after the crack,
    0.25 - 0.06 = 0.19 m (a 0.44 m swing)."""
    lengths = _crack_walk("")
    assert lengths[:6] == pytest.approx([0.16, 0.16, 0.13, 0.25, 0.19, 0.16])


@pytest.mark.parametrize(
    ("max_travel", "L", "last_L", "ok"),
    [(None, 0.28, 0.28, True), (0.34, 0.18, 0.16, True), (0.34, 0.19, 0.16, False)],
)
def test_travel_ok_by_hand(max_travel, L, last_L, ok) -> None:
    assert fs.travel_ok(FootstepConfig(max_travel=max_travel), L, last_L) is ok
