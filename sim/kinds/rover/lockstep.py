"""The rover's lock-step messages as JSON Schemas: what an external agent sees each control
step (`drive._Meter.observe`; the planned path once, at step 0) and what it answers."""

from __future__ import annotations

from typing import Any

_NUM = {"type": "number"}
_VEC3 = {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3}

OBSERVATION: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "cosim rover observation",
    "type": "object",
    "required": ["t", "pose", "velocity", "speed", "yaw_rate", "wheels", "goal"],
    "properties": {
        "t": {"type": "number", "description": "s of simulated time"},
        "pose": {
            "type": "object",
            "required": ["position", "orientation", "yaw", "pitch_down", "roll"],
            "properties": {
                "position": _VEC3,
                "orientation": {
                    "type": "array",
                    "items": _NUM,
                    "minItems": 4,
                    "maxItems": 4,
                    "description": "unit quaternion (x, y, z, w)",
                },
                "yaw": _NUM,
                "pitch_down": _NUM,
                "roll": _NUM,
            },
        },
        "velocity": _VEC3,
        "speed": {"type": "number", "description": "m/s forward"},
        "yaw_rate": {"type": "number", "description": "rad/s"},
        "wheels": {
            "type": "array",
            "minItems": 6,
            "maxItems": 6,
            "description": "front, middle, rear axle; left then right (A1..A6)",
            "items": {
                "type": "object",
                "required": ["omega", "torque", "traction", "normal"],
                "properties": {"omega": _NUM, "torque": _NUM, "traction": _NUM, "normal": _NUM},
            },
        },
        "goal": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2},
        "distance_to_goal": _NUM,
        "path": {
            "type": "array",
            "description": "the planned path (x, y), at step 0 only",
            "items": {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 3},
        },
    },
}

ACTION: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "cosim rover action",
    "type": "object",
    "required": ["wheels"],
    "properties": {
        "wheels": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 6,
            "maxItems": 6,
            "description": "rad/s of the six wheels, A1..A6",
        },
        "steer": {
            "type": "array",
            "items": {"type": "number"},
            "minItems": 4,
            "maxItems": 4,
            "description": "rad, > 0 to the left, of the corner wheels A1, A2, A5, A6 "
            "(rover.steering: corner only; straight ahead when absent)",
        },
    },
}
