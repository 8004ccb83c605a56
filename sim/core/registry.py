"""Map a scenario's `kind:` to its config model and kind class, imported only when used.

Kinds come from the built-in table below and from installed packages that declare them in
the `cosim.kinds` entry-point group (the pytest / Gymnasium plug-in convention), e.g. in the
package's pyproject.toml:

    [project.entry-points."cosim.kinds"]
    my_kind = "my_package:SPEC"    # a sim.core.registry.KindSpec

Config modules are light (pydantic, numpy, shapely); kind modules bring Exudyn and CasADi. So
`cosim validate` never imports Exudyn. A built-in name cannot be taken by a plug-in.
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass, field
from functools import cache
from importlib import metadata
from typing import Any

ENTRY_POINT_GROUP = "cosim.kinds"


@dataclass(frozen=True)
class KindSpec:
    """What the registry knows of a kind before importing it.

    `config` and `kind` are "module:attribute" references to the pydantic model and the
    `sim.core.kind.Kind` subclass. `example` is an example scenario: shipped with a plug-in
    ("package:file.yaml", read with importlib.resources), or for the built-in kinds a path in
    cosim's source tree ("scenarios/grasp_form_rectangle.yaml"). `smoke` are `--set`
    overrides that make a run of the example quick (tests, `cosim check`)."""

    name: str
    config: str
    kind: str
    example: str | None = None
    smoke: tuple[str, ...] = field(default_factory=tuple)


BUILTIN: dict[str, str] = {
    "grasp": "sim.kinds.grasp:SPEC",
    "swarm_capture": "sim.kinds.swarm:CAPTURE",
    "push": "sim.kinds.swarm:PUSH",
    "capture_and_push": "sim.kinds.swarm:CAPTURE_AND_PUSH",
    "rover": "sim.kinds.rover:SPEC",
    "biped": "sim.kinds.biped:SPEC",
    "biped_walk": "sim.kinds.biped:WALK",
}


def load(ref: str) -> Any:
    """The attribute a "module:attribute" reference names."""
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


@cache
def _plugins() -> dict[str, metadata.EntryPoint]:
    found = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in BUILTIN:
            found.setdefault(ep.name, ep)
    return found


def names() -> list[str]:
    """Every kind: the built-in ones, then the installed plug-ins, sorted."""
    return sorted(BUILTIN) + sorted(set(_plugins()) - set(BUILTIN))


def is_kind(name: object) -> bool:
    return isinstance(name, str) and (name in BUILTIN or name in _plugins())


@cache
def spec(name: str) -> KindSpec:
    """The KindSpec of a kind (KeyError if unknown, TypeError if a plug-in's entry point does
    not name a KindSpec)."""
    found = load(BUILTIN[name]) if name in BUILTIN else _plugins()[name].load()
    if not isinstance(found, KindSpec):
        raise TypeError(
            f"entry point {name!r} of group {ENTRY_POINT_GROUP!r} must name a "
            f"sim.core.registry.KindSpec, not {type(found).__name__}"
        )
    if found.name != name:
        raise TypeError(f"kind {name!r} is registered with a KindSpec named {found.name!r}")
    return found


def package(name: str) -> str:
    """The package that declares a kind (the module of its KindSpec reference, or that
    module's package): where the kind's package data lives, e.g. its state schemas in
    `schemas/<name>.json`."""
    module = BUILTIN[name] if name in BUILTIN else _plugins()[name].value
    module = module.partition(":")[0].strip()
    found = importlib.import_module(module)
    return module if hasattr(found, "__path__") else (module.rpartition(".")[0] or module)


def config_class(name: str) -> Any:
    """The pydantic model of a kind."""
    return load(spec(name).config)


def kind_class(name: str) -> Any:
    """The class implementing a kind (problem, refinement, simulation, presentation)."""
    return load(spec(name).kind)


def unknown_kind_message(kind: object) -> str:
    """An error message for an unknown kind, with a suggestion where one is close."""
    known = names()
    close = difflib.get_close_matches(str(kind), known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else ""
    return f"unknown kind {kind!r} (known: {', '.join(known)}){hint}"
