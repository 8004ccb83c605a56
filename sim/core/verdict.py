"""The run's verdict: did physics confirm the plan? One answer at the top of result.json, from
the `verification` blocks the kind's simulations left (their `passed` and `reason`).

Why here and not in each kind: the CLI (`--strict`, the summary's last line), the server and
sweeps read one shape whatever the kind; the kind supplies only its own words, as
`verification["reason"]` (a walk that fell, a grasp that slipped, a rover that stalled)."""

from __future__ import annotations

import textwrap
from typing import Any

NOT_CHECKED = "no solution was simulated, so physics confirmed nothing"


def verdict_of(solutions: list[dict[str, Any]]) -> dict[str, Any]:
    """`{"passed", "checked", "failed", "why"}`: `passed` is True when every simulated solution
    passed its check, False when one failed (`failed` lists their result.json indices, `why`
    one line each, in the kind's words), None when nothing was checked."""
    checked = [
        (i, v)
        for i, s in enumerate(solutions)
        if isinstance(v := s.get("verification"), dict) and "passed" in v
    ]
    if not checked:
        return {"passed": None, "checked": 0, "failed": [], "why": [NOT_CHECKED]}
    failed = [(i, v) for i, v in checked if not v["passed"]]
    return {
        "passed": not failed,
        "checked": len(checked),
        "failed": [i for i, _ in failed],
        "why": [f"#{i}: {v.get('reason') or 'failed its physics check'}" for i, v in failed],
    }


def verdict_lines(verdict: dict[str, Any], width: int = 80) -> list[str]:
    """The verdict as the summary prints it last: a headline, then each failure (`#index:
    reason`), wrapped to `width` columns with its continuation lines indented."""
    if verdict["passed"] is None:
        return [f"verdict: not checked ({NOT_CHECKED})"]
    n = verdict["checked"]
    if verdict["passed"]:
        return [f"verdict: passed (physics confirmed {n} of {n} simulated solutions)"]
    bad = len(verdict["failed"])
    lines = [f"verdict: FAILED ({bad} of {n} simulated solutions)"]
    for why in verdict["why"]:
        lines += textwrap.wrap(why, width, initial_indent="  ", subsequent_indent="    ")
    return lines
