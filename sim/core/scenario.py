"""Load a scenario YAML into its kind's pydantic model, with errors that point at file:line:col.

YAML is parsed with the safe loader into a node tree first, so that every validation error can be
traced back to the line and column of the offending key or value.
"""

from __future__ import annotations

import difflib
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from sim.core import registry
from sim.core.config import FIELD_TAG

MAX_SCENARIO_BYTES = 256 * 1024


@dataclass(frozen=True)
class ScenarioIssue:
    """One problem in a scenario, located in its source."""

    file: str
    line: int
    col: int
    field: str
    message: str

    def __str__(self) -> str:
        if self.line == 0:  # a command-line option: it has no line and column
            return f"{self.file}: {self.field}: {self.message}"
        return f"{self.file}:{self.line}:{self.col}: {self.field}: {self.message}"


@dataclass(frozen=True)
class Override:
    """A `path=value` override and the option the user typed for it (`--seed 3`), so that an
    error names that option."""

    text: str
    label: str = ""

    @property
    def option(self) -> str:
        return self.label or f"--set {self.text}"


class ScenarioError(Exception):
    """A scenario that cannot be used; carries every issue found."""

    def __init__(self, issues: list[ScenarioIssue]):
        self.issues = issues
        super().__init__("\n".join(str(i) for i in issues))


def _real_path(loc: tuple[Any, ...], data: Any) -> tuple[Any, ...]:
    """Drop the parts of a pydantic error location that are not in the data (union tags such
    as the `shape` discriminator's value); a missing last key is kept."""
    out: list[Any] = []
    cur = data
    for n, part in enumerate(loc):
        last = n == len(loc) - 1
        if isinstance(cur, dict):
            if part in cur:
                out.append(part)
                cur = cur[part]
            elif last:
                out.append(part)
        elif isinstance(cur, list) and isinstance(part, int) and part < len(cur):
            out.append(part)
            cur = cur[part]
        elif last and not isinstance(cur, (dict, list)):
            break
    return tuple(out)


def _node_at(root: yaml.Node | None, path: tuple[Any, ...]) -> yaml.Node | None:
    """The node at a path of keys and indices; for a missing key, its parent mapping."""
    node = root
    for part in path:
        if isinstance(node, yaml.MappingNode):
            nxt = next((v for k, v in node.value if k.value == str(part)), None)
            if nxt is None:
                return node
            node = nxt
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int):
            if part >= len(node.value):
                return node
            node = node.value[part]
    return node


def _key_node(root: yaml.Node | None, path: tuple[Any, ...]) -> yaml.Node | None:
    """The key node of the last path element (for unknown-key errors)."""
    parent = _node_at(root, path[:-1])
    if isinstance(parent, yaml.MappingNode):
        for key_node, _value in parent.value:
            if key_node.value == str(path[-1]):
                return key_node
    return parent


def _field_path(path: tuple[Any, ...]) -> str:
    """Dotted field path, list indices in brackets."""
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "<root>"


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation may hold (through Optional, unions, Annotated, lists,
    tuples and dict values)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    found: list[type[BaseModel]] = []
    for arg in typing.get_args(annotation):
        found += _models_in(arg)
    return found


def _keys_at(model: type[BaseModel], path: tuple[Any, ...], data: Any) -> list[str]:
    """The keys the mapping at `path` may have: the fields of the model that holds it (of a
    union, the member that knows most of the keys written there)."""
    models, cur = [model], data
    for part in path:
        if isinstance(part, int):
            cur = cur[part] if isinstance(cur, list) and part < len(cur) else None
            continue
        fields = [m.model_fields[part] for m in models if part in m.model_fields]
        if not fields:
            return []
        models = _models_in(fields[0].annotation)
        cur = cur.get(part) if isinstance(cur, dict) else None
    if not models:
        return []
    written = set(cur) if isinstance(cur, dict) else set()
    best = max(models, key=lambda m: len(written & set(m.model_fields)))
    return list(best.model_fields)


def _unknown_key(model: type[BaseModel] | None, path: tuple[Any, ...], data: Any) -> str:
    if model is None or not path or not isinstance(path[-1], str):
        return "unknown key"
    known = _keys_at(model, path[:-1], data)
    typed = path[-1]
    close = [
        k
        for k in difflib.get_close_matches(typed, known, n=3, cutoff=0.6)
        if _typo_distance(typed, k) <= min(2, max(1, len(typed) // 3))
    ]
    return f"unknown key; did you mean {close[0]!r}?" if close else "unknown key"


def _typo_distance(a: str, b: str) -> int:
    """Edits from `a` to `b`, a swap of neighbours counting one (optimal string alignment):
    a guess is offered only for a typo, not for a word that merely shares letters ('colour'
    is 3 edits from 'closure', though difflib finds them 77 % alike)."""
    d = [[i + j if i * j == 0 else 0 for j in range(len(b) + 1)] for i in range(len(a) + 1)]
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            cost = a[i - 1] != b[j - 1]
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return d[len(a)][len(b)]


def _issues_from_validation(
    err: ValidationError,
    file: str,
    root: yaml.Node | None,
    data: Any,
    model: type[BaseModel] | None = None,
) -> list[ScenarioIssue]:
    issues = []
    seen = set()
    for e in err.errors(include_url=False):
        loc = tuple(e["loc"])
        msg = e["msg"]
        if FIELD_TAG in msg:
            _, field, msg = msg.split(FIELD_TAG, 2)
            loc = loc + tuple(int(p) if p.isdigit() else p for p in field.split("."))
        path = _real_path(loc, data)
        node = _key_node(root, path) if e["type"] == "extra_forbidden" else _node_at(root, path)
        mark = node.start_mark if node is not None else None
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        if e["type"] == "extra_forbidden":
            msg = _unknown_key(model, path, data)
        elif e["type"] == "finite_number":
            msg = _not_finite(_non_finite_value(e.get("input")) or "inf or nan")
        elif msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        issue = ScenarioIssue(file, line, col, _field_path(path), msg)
        if str(issue) not in seen:
            seen.add(str(issue))
            issues.append(issue)
    return issues


def _parse_overrides(overrides: list[str | Override]) -> list[tuple[list[str], Any, str]]:
    out = []
    for item in overrides:
        o = item if isinstance(item, Override) else Override(item)
        key, sep, raw = o.text.partition("=")
        label = o.option
        if not sep or not key.strip():
            raise ScenarioError([ScenarioIssue(label, 0, 0, "<override>", "expected a.b=value")])
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError as exc:
            raise ScenarioError(
                [ScenarioIssue(label, 0, 0, key, f"value is not valid YAML: {exc}")]
            ) from None
        bad = _non_finite_value(value)
        if bad is not None:
            raise ScenarioError([ScenarioIssue(label, 0, 0, key.strip(), _not_finite(bad))])
        out.append((key.strip().split("."), value, label))
    return out


def _non_finite_value(value: Any) -> str | None:
    """The YAML spelling of the first inf or nan in a parsed value, else None."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list):
        for v in value:
            found = _non_finite_value(v)
            if found is not None:
                return found
    return None


def _not_finite(spelled: str) -> str:
    return f"must be a finite number, not {spelled}"


def _node_issues(file: str, root: yaml.Node | None) -> list[ScenarioIssue]:
    """What the schema cannot see: duplicate keys in a mapping (YAML keeps the last one
    silently) and non-finite floats (.inf, -.inf, .nan), located at the node."""
    issues: list[ScenarioIssue] = []

    def at(node: yaml.Node, path: tuple[Any, ...], message: str) -> None:
        mark = node.start_mark
        issues.append(
            ScenarioIssue(file, mark.line + 1, mark.column + 1, _field_path(path), message)
        )

    def walk(node: yaml.Node, path: tuple[Any, ...]) -> None:
        if isinstance(node, yaml.MappingNode):
            first: dict[str, yaml.Node] = {}
            for key, value in node.value:
                name = str(key.value)
                if name in first:
                    line = first[name].start_mark.line + 1
                    at(key, (*path, name), f"duplicate key {name!r} (first at line {line})")
                else:
                    first[name] = key
                walk(value, (*path, name))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                walk(item, (*path, i))
        elif isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:float":
            text = str(node.value).lower().lstrip("+")
            if text in (".inf", "-.inf", ".nan"):
                at(node, path, _not_finite(text))

    if root is not None:
        walk(root, ())
    return issues


def _apply_override(
    data: dict, path: list[str], value: Any, label: str, model: type[BaseModel] | None
) -> tuple[str, ...] | None:
    """Set `path` to `value`, merged into the objects on the way: an object the file does not
    write starts from the model's default for it (so `--set ga.seed=3` keeps the kind's
    `ga.population`), or empty. Returns the path of the first object it made, if any."""
    cur: Any = data
    made: tuple[str, ...] | None = None
    for i, part in enumerate(path[:-1]):
        field = model.model_fields.get(part) if model is not None else None
        models = _models_in(field.annotation) if field is not None else []
        model = models[0] if len(models) == 1 else None  # the object's model, if one
        nxt = cur.get(part) if isinstance(cur, dict) else None
        if nxt is None:
            default = field.get_default(call_default_factory=True) if field else None
            if isinstance(default, BaseModel):
                nxt, model = default.model_dump(mode="json"), type(default)
            else:
                nxt = {}
            cur[part] = nxt
            made = made or tuple(path[: i + 1])
        elif not isinstance(nxt, dict):
            raise ScenarioError(
                [ScenarioIssue(label, 0, 0, ".".join(path[: i + 1]), "is not a mapping")]
            )
        cur = nxt
    cur[path[-1]] = value
    return made


def _blamed(field: str, prefix: tuple[str, ...]) -> bool:
    """Whether an issue at `field` lies in the object an override made at `prefix`."""
    dotted = ".".join(prefix)
    return field == dotted or field.startswith((f"{dotted}.", f"{dotted}["))


def parse_scenario(
    text: str,
    file: str = "<scenario>",
    overrides: list[str | Override] | None = None,
    scenario_dir: str | Path | None = None,
) -> BaseModel:
    """Parse and validate scenario text; raise ScenarioError with located issues.

    `scenario_dir` is the folder that files named in the scenario are relative to; kinds see it
    as `info.context["scenario_dir"]` in their validators. Without it (text from the network,
    say) there is no folder, and a kind must refuse scenarios that name files.
    """
    if len(text.encode()) > MAX_SCENARIO_BYTES:
        raise ScenarioError(
            [ScenarioIssue(file, 1, 1, "<file>", f"larger than {MAX_SCENARIO_BYTES} bytes")]
        )
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        line, col = (mark.line + 1, mark.column + 1) if mark else (1, 1)
        problem = getattr(exc, "problem", None) or str(exc)
        if "'\\t'" in problem:
            problem = "tab character in indentation; indent YAML with spaces"
        raise ScenarioError([ScenarioIssue(file, line, col, "<yaml>", problem)]) from None
    if not isinstance(data, dict):
        raise ScenarioError([ScenarioIssue(file, 1, 1, "<root>", "expected a mapping of fields")])
    node_issues = _node_issues(file, root)

    parsed_overrides = _parse_overrides(overrides or [])
    made: list[tuple[tuple[str, ...], str]] = []  # objects overrides made, and by which
    for path, value, label in parsed_overrides:
        kind_now = data.get("kind")
        model = registry.config_class(kind_now) if registry.is_kind(kind_now) else None
        prefix = _apply_override(data, path, value, label, model)
        if prefix is not None:
            made.append((prefix, label))

    kind = data.get("kind")
    kind_node = _node_at(root, ("kind",)) if "kind" in data else None
    mark = kind_node.start_mark if kind_node is not None else None
    kline, kcol = (mark.line + 1, mark.column + 1) if mark else (1, 1)
    if kind is None:
        raise ScenarioError([ScenarioIssue(file, 1, 1, "kind", "Field required")])
    if not registry.is_kind(kind):
        raise ScenarioError(
            [ScenarioIssue(file, kline, kcol, "kind", registry.unknown_kind_message(kind))]
        )
    config_cls = registry.config_class(kind)
    try:
        config = config_cls.model_validate(data, context={"scenario_dir": scenario_dir})
    except ValidationError as err:
        issues = _issues_from_validation(err, file, root, data, config_cls)
        where = {(i.line, i.col) for i in node_issues}
        issues = node_issues + [i for i in issues if (i.line, i.col) not in where]
        issues.sort(key=lambda i: (i.file != file, i.line, i.col))
        # an error in an overridden field points at the override, not the file
        relabelled = []
        for issue in issues:
            for path, _value, label in parsed_overrides:
                dotted = ".".join(path)
                if (
                    issue.field == dotted
                    or f"{issue.field}.".startswith(f"{dotted}.")
                    or (dotted.startswith(f"{issue.field}."))
                ):
                    issue = ScenarioIssue(label, 0, 0, issue.field, issue.message)
            if issue.line:  # in an object the file does not write: the override that made it
                for prefix, label in made:
                    if _blamed(issue.field, prefix):
                        issue = ScenarioIssue(label, 0, 0, issue.field, issue.message)
                        break
            relabelled.append(issue)
        raise ScenarioError(relabelled) from None
    if node_issues:
        raise ScenarioError(node_issues)
    return config


def load_scenario(path: str | Path, overrides: list[str | Override] | None = None) -> BaseModel:
    """Read a scenario file from disk and validate it."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        issue = ScenarioIssue(str(p), 1, 1, "<file>", exc.strerror or str(exc))
        raise ScenarioError([issue]) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError([ScenarioIssue(str(p), 1, 1, "<file>", "not UTF-8 text")]) from None
    return parse_scenario(text, str(p), overrides, scenario_dir=p.parent)


def dump_scenario(config: BaseModel) -> str:
    """The resolved scenario (defaults filled in) as YAML text."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False, allow_unicode=True)
