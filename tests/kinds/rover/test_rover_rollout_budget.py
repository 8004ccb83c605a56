"""The rollout keeps only the steps it drives: one standing step after the last path's
arrival, not the whole time budget (2 path lengths at cruise + 5 s)."""

from __future__ import annotations

import numpy as np

from sim.kinds.rover.follower import rollout


def test_the_rollout_ends_one_step_after_the_last_arrival(flat) -> None:
    """Two straight paths east, 8 m and 4 m: the budget is (2 x 8 / 1 + 5) / 0.2 = 105 steps,
    the longer path arrives within about 45; the arrays end one standing step later."""
    x = np.linspace(2.0, 10.0, 33)
    paths = np.stack([np.column_stack([x, np.full(33, 4.0)])] * 2)
    n = np.array([33, 17])  # the second path ends at x = 6
    ro = rollout(paths, n, flat)
    K = ro.moving.shape[1]
    assert K < 60 and ro.xy.shape == (2, K + 1, 2) and ro.yaw.shape == (2, K + 1)
    assert ro.moving[0, : K - 1].all() and not ro.moving[:, K - 1].any()
    assert np.array_equal(ro.xy[:, -1], ro.xy[:, -2])
    assert ro.moving[1].sum() < ro.moving[0].sum()
    # arrived within goal_tol (0.5 m) of each end
    assert np.linalg.norm(ro.xy[0, -1] - [10.0, 4.0]) <= 0.5
    assert np.linalg.norm(ro.xy[1, -1] - [6.0, 4.0]) <= 0.5
