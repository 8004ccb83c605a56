"""The control protocol of `cosim serve`, client side: keys, replies and errors in one place.

Queryables (server in `tools/serve.py`), all replies JSON:

- `cosim/ctl/scenarios`: `[{"file", "name", "kind", "description"}]`;
- `cosim/ctl/run`, payload scenario YAML text (≤ 256 kB, no selector parameters):
  `{"run_id", "state": "queued"}`;
- `cosim/ctl/status/<run_id>`: `{"run_id", "state", "run_dir", "error", "exitcode", ...}` with
  state one of queued, running, cancelling, ok, failed, cancelled;
- `cosim/ctl/cancel/<run_id>`: the status after the cancel request;
- `cosim/ctl/runs`: the status of every run the server remembers, oldest first, each without
  `pid` and with `run_dir` relative to the server's runs folder.

Replies and error replies are labelled `application/json` (Zenoh's Encoding).

Errors come back as Zenoh error replies `{"error": message, "issues": [lines]}`, raised here as
`ControlError`.
"""

from __future__ import annotations

import json
import time
from typing import Any

import zenoh

from bridge import zenoh_wire

SCENARIOS = f"{zenoh_wire.CTL}/scenarios"
RUN = f"{zenoh_wire.CTL}/run"
STATUS = f"{zenoh_wire.CTL}/status"
CANCEL = f"{zenoh_wire.CTL}/cancel"
JSON = zenoh.Encoding.APPLICATION_JSON
RUNS = f"{zenoh_wire.CTL}/runs"
FINAL_STATES = frozenset({"ok", "failed", "cancelled"})


class ControlError(RuntimeError):
    """An error reply from the server (or no reply at all)."""

    def __init__(self, message: str, issues: list[str] | None = None) -> None:
        self.message = message
        self.issues = issues or []
        super().__init__("\n".join([message, *self.issues]))


def error_payload(message: str, issues: list[str] | None = None) -> bytes:
    return json.dumps({"error": message, "issues": issues or []}).encode()


def request(
    session: zenoh.Session, key: str, payload: bytes | str | None = None, timeout_s: float = 10.0
) -> Any:
    """One query, one reply: the decoded JSON, or ControlError."""
    data = payload.encode() if isinstance(payload, str) else payload
    replies = session.get(key, payload=data, timeout=timeout_s)
    for reply in replies:
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
        raw = reply.err.payload.to_bytes()
        try:
            body = json.loads(raw)
            raise ControlError(str(body.get("error", raw)), list(body.get("issues") or []))
        except (ValueError, AttributeError):
            raise ControlError(raw.decode("utf-8", "replace")) from None
    raise ControlError(f"no cosim server answered {key} within {timeout_s:g} s")


def list_scenarios(session: zenoh.Session) -> list[dict[str, Any]]:
    return request(session, SCENARIOS)


def submit_run(session: zenoh.Session, scenario_text: str | bytes) -> str:
    """Start a run from scenario YAML; returns its run id (ControlError with the issues)."""
    payload = scenario_text if isinstance(scenario_text, bytes) else scenario_text.encode()
    return request(session, RUN, payload)["run_id"]


def run_status(session: zenoh.Session, run_id: str) -> dict[str, Any]:
    return request(session, f"{STATUS}/{run_id}")


def cancel_run(session: zenoh.Session, run_id: str) -> dict[str, Any]:
    return request(session, f"{CANCEL}/{run_id}")


def list_runs(session: zenoh.Session) -> list[dict[str, Any]]:
    """The status of every run the server remembers (queued, running and finished)."""
    return request(session, RUNS)


def wait_for_run(
    session: zenoh.Session, run_id: str, timeout_s: float = 120.0, poll_s: float = 0.2
) -> dict[str, Any]:
    """Poll status until the run reaches a final state; TimeoutError after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while True:
        status = run_status(session, run_id)
        if status["state"] in FINAL_STATES:
            return status
        if time.monotonic() > deadline:
            raise TimeoutError(f"run {run_id} still {status['state']} after {timeout_s:g} s")
        time.sleep(poll_s)
