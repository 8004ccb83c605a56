"""The kind's plots (from its `/views` frame) resolved against the state leaves recorded.

A plot names leaves by entity path, where `*` is one level and a trailing `/**` a subtree
(Rerun's own entity filters have no single-level wildcard: `$origin/*/active` matches nothing
there), so the sink expands the patterns itself against the paths that have data and gives the
blueprint explicit paths. Series names come from the plot (`"robot r{0}"`: `{0}` is the level
the first `*` matched). Plots whose leaves are states (`states` given) become lanes of a
state timeline; those leaves are logged as state changes, not as lines.

State roots no plot covers get one plot per top-level key (a quantity), split so no plot holds
more than `MAX_SERIES` series.
"""

from __future__ import annotations

import contextlib
import re
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

MAX_SERIES = 12  # more lines than this on one axis cannot be told apart


@dataclass(frozen=True)
class SeriesSpec:
    pattern: re.Pattern[str]
    path: str
    name: str
    color: tuple[int, int, int] | None


@dataclass(frozen=True)
class PlotSpec:
    name: str
    timeline: str
    series: tuple[SeriesSpec, ...]
    states: tuple[dict[str, Any], ...] | None

    @property
    def lanes(self) -> bool:
        return self.states is not None


@dataclass(frozen=True)
class Line:
    """One resolved series: the entity path with data, and its legend name and colour."""

    path: str
    name: str
    color: tuple[int, int, int] | None


def compile_path(path: str) -> re.Pattern[str]:
    """`a/*/b` (one level per `*`) and `a/**` (a and everything below) as a regex."""
    path = path.strip("/")
    subtree = path.endswith("/**") or path == "**"
    if subtree:
        path = path[:-3] if path.endswith("/**") else ""
    parts = [("([^/]+)" if p == "*" else re.escape(p)) for p in path.split("/") if p]
    body = "/".join(parts)
    if subtree:
        body = f"{body}(?:/.*)?" if body else ".*"
    return re.compile(f"^{body}$")


def parse(plots: Iterable[dict[str, Any]]) -> list[PlotSpec]:
    specs = []
    for p in plots:
        raw = p.get("series") or [{"path": c} for c in p.get("contents") or []]
        series = tuple(
            SeriesSpec(
                compile_path(str(s["path"])),
                str(s["path"]).strip("/"),
                str(s.get("name") or ""),
                tuple(s["color"]) if s.get("color") else None,  # type: ignore[arg-type]
            )
            for s in raw
            if s.get("path")
        )
        if not series:
            continue
        states = p.get("states")
        specs.append(
            PlotSpec(
                str(p.get("name", "")),
                str(p.get("timeline", "sim_time")),
                series,
                tuple(states) if states is not None else None,
            )
        )
    return specs


def natural_key(path: str) -> list[tuple[int, int | str]]:
    """Sorts `robots/10` after `robots/9`."""
    return [(0, int(p)) if p.isdigit() else (1, p) for p in path.split("/")]


def resolve_name(spec: SeriesSpec, match: re.Match[str], path: str, origin: str = "") -> str:
    """The legend name of `path` matched by `spec`: its template filled, else the path below
    `origin`."""
    if spec.name:
        try:
            return spec.name.format(*match.groups())
        except (IndexError, KeyError, ValueError):
            return spec.name
    rel = path[len(origin) :].strip("/") if origin and path.startswith(origin) else path
    return rel or path.rsplit("/", 1)[-1]


def resolve(spec: PlotSpec, paths: Iterable[str]) -> list[Line]:
    """The series of `spec` that have data among `paths`, in natural order, each once."""
    paths = sorted(set(paths), key=natural_key)
    found: list[tuple[SeriesSpec, re.Match[str], str]] = []
    seen: set[str] = set()
    for s in spec.series:
        for path in paths:
            m = s.pattern.match(path)
            if m and path not in seen:
                seen.add(path)
                found.append((s, m, path))
    origin = common_origin([p for _, _, p in found])
    return [Line(p, resolve_name(s, m, p, origin), s.color) for s, m, p in found]


def common_origin(paths: list[str]) -> str:
    """The longest entity path every one of `paths` lies under (a path's own parent if one)."""
    if not paths:
        return ""
    split = [p.split("/") for p in paths]
    out = []
    for parts in zip(*split, strict=False):
        if len(set(parts)) != 1:
            break
        out.append(parts[0])
    if len(out) == min(len(s) for s in split):
        out = out[:-1]
    return "/".join(out)


def chunks(lines: list[Line], size: int = MAX_SERIES) -> list[list[Line]]:
    """`lines` in groups of at most `size`, as even as possible."""
    if len(lines) <= size:
        return [lines] if lines else []
    n = -(-len(lines) // size)
    per = -(-len(lines) // n)
    return [lines[i : i + per] for i in range(0, len(lines), per)]


def covers(specs: list[PlotSpec], root: str) -> bool:
    """Whether any plot shows leaves of the state root `root` (e.g. `grasp/state`)."""
    return any(s.path == root or s.path.startswith(root + "/") for p in specs for s in p.series)


def fallback(root: str, paths: Iterable[str]) -> list[tuple[str, list[Line]]]:
    """(name, series) plots of a root no plot covers: one per top-level key, at most a dozen
    series each."""
    groups: dict[str, list[str]] = {}
    for path in sorted(paths, key=natural_key):
        rel = path[len(root) :].strip("/")
        groups.setdefault(rel.split("/", 1)[0], []).append(path)
    out = []
    for key, group in groups.items():
        lines = [Line(p, p[len(root) :].strip("/"), None) for p in group]
        parts = chunks(lines)
        for i, part in enumerate(parts):
            suffix = f" ({i + 1}/{len(parts)})" if len(parts) > 1 else ""
            out.append((f"{root}/{key}{suffix}", part))
    return out


def state_text(value: Any) -> str:
    """A state leaf's value as the text a lane shows and a `State.value` names."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def state_style(
    states: tuple[dict[str, Any], ...], name: str, value: str
) -> tuple[str, tuple[int, int, int] | None]:
    """(label, colour) of `value` in a lane named `name`."""
    chosen = next((s for s in states if s.get("value") == value), None)
    chosen = chosen or next((s for s in states if s.get("value") == "*"), None) or {}
    label = str(chosen.get("label") or "{value}")
    with contextlib.suppress(IndexError, KeyError, ValueError):
        label = label.format(name=name, value=value)
    color = chosen.get("color")
    return label, tuple(color) if color else None  # type: ignore[return-value]
