"""Admission of `cosim serve` run requests: remote input is untrusted, so a request is only
ever scenario YAML text, checked here before anything runs: at most 256 kB of UTF-8, no
selector parameters, no YAML tags, anchors or aliases (no constructors, no alias bombs), then
the kind's schema (unknown keys such as an `out:` path are errors), then the server's budget
caps against the scenario's own `cost()`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import yaml

MAX_PAYLOAD = 256 * 1024


class RequestError(ValueError):
    """A control request refused, with the lines to send back."""

    def __init__(self, message: str, issues: list[str] | None = None) -> None:
        self.message, self.issues = message, issues or []
        super().__init__(message)


@dataclass(frozen=True)
class Caps:
    """Server-side limits on top of each kind's schema caps, by the names of the scenario's
    `cost()` items (`sim.core.config.CostItem`)."""

    max_evaluations: int = 200_000  # population x generations
    max_refinements: int = 8
    max_simulations: int = 8
    max_sim_steps: int = 2_000_000  # integration steps of one simulation (duration / step)
    max_control_steps: int = 50_000  # control steps of one simulation (duration x control_hz)
    max_lockstep_wait_s: float = 60.0  # how long a lock-step run may wait for its agent
    max_flow_depth: int = 32  # nesting of [ and { in the YAML text

    def limits(self) -> dict[str, float]:
        """The caps by cost item name: the only names the server limits."""
        return {
            "evaluations": self.max_evaluations,
            "refinements": self.max_refinements,
            "simulations": self.max_simulations,
            "sim_steps": self.max_sim_steps,
            "control_steps": self.max_control_steps,
            "lockstep_wait_s": self.max_lockstep_wait_s,
        }

    def limit(self, name: str) -> float | None:
        """The cap of a cost item, None where the server sets none."""
        return self.limits().get(name)


def check_request(payload: bytes | None, parameters: str, caps: Caps) -> Any:
    """The validated scenario of a run request, or RequestError saying what is wrong."""
    from sim.core.scenario import ScenarioError, parse_scenario

    if parameters:
        raise RequestError("selector parameters are not accepted: send scenario YAML text only")
    if not payload:
        raise RequestError("empty request: the payload must be scenario YAML text")
    if len(payload) > MAX_PAYLOAD:
        raise RequestError(f"payload of {len(payload)} bytes is over the {MAX_PAYLOAD} byte cap")
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError:
        raise RequestError("payload is not UTF-8 text") from None
    try:
        depth = 0
        for token in yaml.scan(text, Loader=yaml.SafeLoader):
            if isinstance(token, yaml.FlowSequenceStartToken | yaml.FlowMappingStartToken):
                depth += 1
                if depth > caps.max_flow_depth:
                    raise RequestError(f"YAML nested deeper than {caps.max_flow_depth} levels")
            elif isinstance(token, yaml.FlowSequenceEndToken | yaml.FlowMappingEndToken):
                depth -= 1
            if isinstance(token, yaml.TagToken):
                raise RequestError("YAML tags (!!python/..., !tag) are not accepted")
            if isinstance(token, yaml.AnchorToken | yaml.AliasToken):
                raise RequestError("YAML anchors and aliases (&a, *a) are not accepted")
    except yaml.YAMLError:
        pass  # parse_scenario reports the syntax error with its line and column
    try:
        config = parse_scenario(text, "<request>")
    except ScenarioError as exc:
        raise RequestError("invalid scenario", [str(i) for i in exc.issues]) from None
    for item in config.cost():
        cap = caps.limit(item.name)
        if cap is not None and item.value > cap:
            raise RequestError(
                f"budget over the server cap: {item.source} = {item.value:.6g}, "
                f"capped at {cap:g} here"
            )
    return config
