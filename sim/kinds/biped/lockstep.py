"""The biped's lock-step messages as JSON Schemas: what an external agent sees each control
step (joint states, base pose, contact forces; the gait's P once, at step 0) and what it
answers (joint targets, optional rates and feed-forward torques)."""

from __future__ import annotations

from typing import Any

_NUM = {"type": "number"}


def _vec(n: int, description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "array", "items": _NUM, "minItems": n, "maxItems": n}
    return out | ({"description": description} if description else {})


OBSERVATION: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "cosim biped observation",
    "type": "object",
    "required": ["t", "joints", "base", "contacts"],
    "properties": {
        "t": {"type": "number", "description": "s of simulated time"},
        "joints": {
            "type": "object",
            "required": ["q", "qd"],
            "properties": {"q": _vec(14, "rad"), "qd": _vec(14, "rad/s")},
        },
        "base": {
            "type": "object",
            "required": ["position", "quaternion", "yaw_pitch_roll", "velocity", "angular_rates"],
            "properties": {
                "position": _vec(3, "m"),
                "quaternion": _vec(4, "(x, y, z, w)"),
                "yaw_pitch_roll": _vec(3, "rad"),
                "velocity": _vec(3, "m/s"),
                "angular_rates": _vec(3, "rad/s"),
            },
        },
        "contacts": {
            "type": "object",
            "description": "force on each foot, N",
            "properties": {"left": _vec(3), "right": _vec(3)},
        },
        "gait": _vec(9, "the optimised P1..P9, at step 0 only"),
    },
}

ACTION: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "cosim biped action",
    "type": "object",
    "required": ["joint_targets"],
    "properties": {
        "joint_targets": _vec(14, "rad, the joints' PD set points"),
        "joint_velocities": _vec(14, "rad/s, the PD's rate set points (default 0)"),
        "joint_torques": _vec(14, "N m feed-forward (default 0)"),
    },
}
