"""JSON Schemas for the message types on our topics, so Foxglove opens our MCAP files as is.

The `foxglove.*` files in `schemas/` are copied verbatim from Foxglove's published JSON Schemas
(github.com/foxglove/foxglove-sdk, `schemas/jsonschema/`, commit ca8a1ced73b2, MIT licence).
They mark every field required: a message Foxglove renders must be complete (see
`sim.core.foxglove` for builders that fill every field).

The generic `cosim.*` schemas (solutions, generations, views) are files here too; a kind's own
state schema is package data of the kind's package (`<package>/schemas/cosim.<Name>.json`, the
package `sim.core.registry.package` names), so a kind brings its schema without the bridge
knowing it. A `cosim.<Name>` schema without a file anywhere (a plug-in kind that ships none)
is a permissive object schema titled with its name.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any

from jsonschema import Draft202012Validator

FOXGLOVE_SCHEMAS = (
    "foxglove.SceneUpdate",
    "foxglove.FrameTransforms",
    "foxglove.PosesInFrame",
    "foxglove.Log",
)


@cache
def _kind_packages() -> tuple[str, ...]:
    """The packages of every registered kind, each once, in the registry's order."""
    from sim.core import registry

    found: list[str] = []
    for kind in registry.names():
        try:
            package = registry.package(kind)
        except Exception:  # a broken plug-in is reported where it is used, not here
            continue
        if package not in found:
            found.append(package)
    return tuple(found)


@cache
def _file_text(name: str) -> str | None:
    path = resources.files("bridge") / "schemas" / f"{name}.json"
    if path.is_file():
        return path.read_text(encoding="utf-8")
    if not name.startswith("cosim."):
        return None
    for package in _kind_packages():
        path = resources.files(package) / "schemas" / f"{name}.json"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    return None


def is_placeholder(name: str) -> bool:
    """True when `name` has no schema file: a permissive object schema stands in for it."""
    return _file_text(name) is None


@cache
def schema(name: str) -> dict[str, Any]:
    """The JSON Schema of `name` as a dict (shared: do not mutate)."""
    text = _file_text(name)
    if text is not None:
        value = json.loads(text)
        if value.get("title") != name:
            raise ValueError(f"schema file {name}.json is titled {value.get('title')!r}")
        return value
    if name.startswith("cosim."):
        return {"title": name, "type": "object"}
    raise KeyError(f"no JSON Schema for {name!r} (foxglove.* need a file in bridge/schemas/)")


@cache
def schema_bytes(name: str) -> bytes:
    """The schema as written into MCAP Schema records: the file's bytes when there is a file."""
    text = _file_text(name)
    if text is not None:
        schema(name)  # checks the title
        return text.encode("utf-8")
    return json.dumps(schema(name), separators=(",", ":")).encode("utf-8")


@cache
def _validator(name: str) -> Draft202012Validator:
    value = schema(name)
    Draft202012Validator.check_schema(value)
    return Draft202012Validator(value)


def validate(name: str, data: Any) -> None:
    """Raise `jsonschema.ValidationError` (the most relevant one) when `data` does not fit."""
    _validator(name).validate(data)


def errors(name: str, data: Any) -> list[str]:
    """Every validation error as `path: message`, empty when `data` fits."""
    out = []
    for err in _validator(name).iter_errors(data):
        path = "/".join(str(p) for p in err.absolute_path) or "<root>"
        out.append(f"{path}: {err.message}")
    return out
