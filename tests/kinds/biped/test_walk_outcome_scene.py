"""A walk's outcome in the 3D scene: a green label where it ended when the check passed, a
red one and a red ball at the centre of mass when it failed (a fall reads as a fall in
Rerun and Foxglove, not only as a log line)."""

from __future__ import annotations

from bridge import schemas
from sim.kinds.biped.kind import FAILED_RGBA, PASSED_RGBA, outcome_scene


def test_a_passed_walk_is_a_green_label_above_where_it_ended():
    scene = outcome_scene([1.0, 2.0, 0.6], {"passed": True}, "walked 4 steps", 7)
    assert schemas.errors("foxglove.SceneUpdate", scene) == []
    (entity,) = scene["entities"]
    (label,) = entity["texts"]
    assert entity["id"] == "outcome" and entity["spheres"] == []
    assert label["text"] == "walked 4 steps: passed" and label["color"] == PASSED_RGBA
    assert label["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 1.1}


def test_a_failed_walk_is_red_with_its_reason_and_a_ball_where_it_fell():
    summary = {"passed": False, "reason": "the biped fell at 4.40 s; it ended 1.23 m away"}
    scene = outcome_scene([0.5, 0.2, 0.3], summary, "fell at 4.40 s", 9)
    assert schemas.errors("foxglove.SceneUpdate", scene) == []
    (entity,) = scene["entities"]
    (label,) = entity["texts"]
    (ball,) = entity["spheres"]
    assert label["text"] == "FAILED: the biped fell at 4.40 s; it ended 1.23 m away"
    assert label["color"] == FAILED_RGBA and ball["color"] == FAILED_RGBA
    assert ball["pose"]["position"] == {"x": 0.5, "y": 0.2, "z": 0.3}
