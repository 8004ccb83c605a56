"""The swarm kinds' lock-step messages as JSON Schemas: what an external agent sees each
control step (`Mission.observation`) and what it answers."""

from __future__ import annotations

from typing import Any

_XY = {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}
_POSE = {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}
_TASK = {
    "type": "object",
    "required": ["mode", "target", "target_velocity", "speed"],
    "properties": {
        "mode": {"enum": ["go", "press", "push", "hold", "stop"]},
        "target": _XY,
        "target_velocity": _XY,
        "speed": {"type": "number"},
        "direction": _XY,
    },
}

OBSERVATION: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "cosim swarm observation",
    "type": "object",
    "required": ["t", "dt", "phase", "robots", "object", "obstacles"],
    "properties": {
        "t": {"type": "number", "description": "s of simulated time"},
        "dt": {"type": "number", "description": "s per control step"},
        "phase": {"type": "string"},
        "robots": {
            "type": "object",
            "description": "by robot id (r0, r1, ...)",
            "additionalProperties": {
                "type": "object",
                "required": ["pose", "velocity", "radius", "task"],
                "properties": {
                    "pose": _POSE,
                    "velocity": _POSE,
                    "radius": {"type": "number"},
                    "task": _TASK,
                },
            },
        },
        "object": {
            "type": "object",
            "required": ["pose", "velocity"],
            "properties": {"pose": _POSE, "velocity": _POSE},
        },
        "obstacles": {
            "type": "array",
            "items": {
                "type": "object",
                "required": ["position", "velocity", "radius"],
                "properties": {"position": _XY, "velocity": _XY, "radius": {"type": "number"}},
            },
        },
    },
}

ACTION: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "cosim swarm action",
    "type": "object",
    "required": ["wheels"],
    "properties": {
        "wheels": {
            "type": "object",
            "description": "rad/s of the left and right wheel, by robot id",
            "additionalProperties": {
                "type": "array",
                "items": {"type": "number"},
                "minItems": 2,
                "maxItems": 2,
            },
        },
        "avoidances": {
            "type": "integer",
            "minimum": 0,
            "description": "sidesteps the agent's planner took so far (for result.json)",
        },
    },
}
