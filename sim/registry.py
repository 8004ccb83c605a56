"""Map a scenario's `kind:` to its config model and kind module, imported only when used.

Config modules are light (pydantic, numpy, shapely); kind modules bring Exudyn and CasADi. So
`cosim validate` never imports Exudyn.
"""

from __future__ import annotations

import difflib
import importlib
from typing import Any

KINDS: dict[str, tuple[str, str]] = {
    "grasp": ("sim.grasp_config:GraspConfig", "sim.grasp:GraspKind"),
    "swarm_capture": ("sim.swarm_config:SwarmCaptureConfig", "sim.swarm:SwarmCaptureKind"),
    "push": ("sim.swarm_config:PushKindConfig", "sim.push:PushKind"),
    "capture_and_push": ("sim.swarm_config:CaptureAndPushConfig", "sim.push:CaptureAndPushKind"),
    "rover": ("sim.kinds.rover.config:RoverConfig", "sim.kinds.rover.kind:RoverKind"),
}


def _load(ref: str) -> Any:
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


def config_class(kind: str) -> Any:
    """The pydantic model of a kind."""
    return _load(KINDS[kind][0])


def kind_class(kind: str) -> Any:
    """The class implementing a kind (problem, refinement, simulation)."""
    return _load(KINDS[kind][1])


def unknown_kind_message(kind: object) -> str:
    """An error message for an unknown kind, with a suggestion where one is close."""
    known = ", ".join(sorted(KINDS))
    close = difflib.get_close_matches(str(kind), list(KINDS), n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"unknown kind {kind!r} (known: {known}){hint}"
