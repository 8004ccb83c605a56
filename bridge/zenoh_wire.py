"""How a Frame travels over Zenoh, defined once for the sink, the recorder and the live viewer.

The README's Zenoh section documents this for other programs.

- Key: `cosim/<run_id>/<topic without its leading slash>`, e.g.
  `cosim/grasp_form_rectangle-20261212-190000-s1/grasp/state`.
- Payload: `codec.encode(frame)`, byte for byte what the MCAP message holds.
- Encoding: `application/json;<schema>` so generic Zenoh tools see JSON and the schema name.
- Attachment (the part a recorder needs to rebuild the Frame exactly): 8 bytes of
  `log_time_ns` as a little-endian signed int64, then the schema name in UTF-8. The schema is
  repeated here rather than read from the encoding because an attachment is one opaque field
  we fully control, while an encoding's schema suffix may be rewritten by other tools.

Reserved first chunks under `cosim/`: `ctl` (control queryables), `@live` (liveliness
tokens) and `@run` (run facts); a run id can be none of them, nor contain Zenoh's special
characters.

Run facts: when a run starts, its sink puts what the run's own MCAP holds besides frames on
`cosim/@run/<run_id>/<name>`: `scenario.yaml` (the resolved scenario), `object.json` (the
kind's facts), `metadata.json` (the MCAP's `cosim` metadata record, as a JSON object) and
`topics.json` (every topic the run will write, `{"/grasp/state": "cosim.GraspState", ...}`:
a live viewer announces them all before the first frame; a topic may stay empty), and
answers queries on `cosim/@run/<run_id>/**` while it streams, for recorders that join late.
So a bag recorded over Zenoh carries the scenario and can be verified by re-running it. Each
fact is labelled with its encoding (`fact_encoding`: `application/yaml`, `application/json`).

A chunk starting with `@` is matched only by itself (Zenoh's rule for verbatim chunks):
`cosim/**` does not match `cosim/@run/...` or `cosim/@live/...`; subscribe to those keys
explicitly.
"""

from __future__ import annotations

import contextlib
import json
import re
import struct
from collections.abc import Callable
from typing import Any

import zenoh

from bridge import codec
from sim.core.frames import Frame

PREFIX = "cosim"
CTL = f"{PREFIX}/ctl"
LIVE = f"{PREFIX}/@live"
RUN_FACTS = f"{PREFIX}/@run"
METADATA_FACT = "metadata.json"
#: every topic the run will write with its schema (a JSON object), put before its first frame
TOPICS_FACT = "topics.json"
_LOG_TIME = struct.Struct("<q")
_RUN_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,199}$")
_RESERVED = {"ctl"}


def check_run_id(run_id: str) -> str:
    """The run id, if it can be a single key chunk that is not reserved; else ValueError."""
    if not _RUN_ID.fullmatch(run_id) or run_id in _RESERVED:
        raise ValueError(
            f"run id {run_id!r} cannot be a Zenoh key chunk: use letters, digits, _ . - "
            "(not 'ctl', at most 200 characters)"
        )
    return run_id


def key_for(run_id: str, topic: str) -> str:
    """`cosim/<run_id>/<topic without leading slash>`."""
    suffix = topic.lstrip("/")
    if not suffix or any(c in suffix for c in "*$#?") or "//" in suffix or suffix.endswith("/"):
        raise ValueError(f"topic {topic!r} cannot be a Zenoh key suffix")
    return f"{PREFIX}/{run_id}/{suffix}"


def live_key(run_id: str) -> str:
    return f"{LIVE}/{run_id}"


def facts_key(run_id: str, name: str = "**") -> str:
    """`cosim/@run/<run_id>/<name>`: where a run's facts (scenario, ...) are put and served."""
    return f"{RUN_FACTS}/{check_run_id(run_id)}/{name}"


def split_facts_key(key: str) -> tuple[str, str] | None:
    """(run_id, fact name) of a run-facts key, else None."""
    prefix = f"{RUN_FACTS}/"
    if not key.startswith(prefix):
        return None
    run_id, _, name = key[len(prefix) :].partition("/")
    return (run_id, name) if run_id and name else None


def watch_runs(
    session: zenoh.Session,
    on_start: Callable[[str], None],
    on_end: Callable[[str], None],
) -> Any:
    """Call `on_start(run_id)` when a run's liveliness token appears (also for runs already
    streaming) and `on_end(run_id)` when it goes (the run ended, or its process died).
    Returns the liveliness subscriber (undeclare it to stop)."""

    def changed(sample: zenoh.Sample) -> None:
        run_id = str(sample.key_expr)[len(LIVE) + 1 :]
        with contextlib.suppress(Exception):  # a Zenoh thread: never raise out of here
            (on_start if sample.kind == zenoh.SampleKind.PUT else on_end)(run_id)

    return session.liveliness().declare_subscriber(f"{LIVE}/*", changed, history=True)


def parse_topics(key: str, payload: bytes) -> tuple[str, dict[str, str]] | None:
    """(run_id, {topic: schema}) of a run's `topics.json` fact at `key`; None for any other
    key, or a payload that is not a JSON object of strings."""
    where = split_facts_key(key)
    if where is None or where[1] != TOPICS_FACT:
        return None
    try:
        topics = json.loads(payload)
    except ValueError:  # bad UTF-8 is a ValueError too
        return None
    if not isinstance(topics, dict):
        return None
    if not all(isinstance(t, str) and isinstance(s, str) for t, s in topics.items()):
        return None
    return where[0], topics


def topics_from_sample(sample: zenoh.Sample) -> tuple[str, dict[str, str]] | None:
    """`parse_topics` of a put sample; None for a delete or any other sample."""
    if sample.kind != zenoh.SampleKind.PUT:
        return None
    return parse_topics(str(sample.key_expr), sample.payload.to_bytes())


def split_key(key: str) -> tuple[str, str] | None:
    """(run_id, MCAP topic) of a frame key, or None for keys that carry no run frames."""
    parts = key.split("/", 2)
    if len(parts) < 3 or parts[0] != PREFIX:
        return None
    run_id, rest = parts[1], parts[2]
    if run_id in _RESERVED or run_id.startswith("@") or not rest:
        return None
    return run_id, "/" + rest


def encoding_for(schema: str) -> zenoh.Encoding:
    return zenoh.Encoding.APPLICATION_JSON.with_schema(schema)


def fact_encoding(name: str) -> zenoh.Encoding:
    """The encoding of a run fact, from its file name (`scenario.yaml`, `object.json`)."""
    if name.endswith((".yaml", ".yml")):
        return zenoh.Encoding.APPLICATION_YAML
    if name.endswith(".json"):
        return zenoh.Encoding.APPLICATION_JSON
    return zenoh.Encoding.APPLICATION_OCTET_STREAM


def attachment_for(frame: Frame) -> bytes:
    return attachment_with(frame, attachment_schema(frame.schema))


def attachment_schema(schema: str) -> bytes:
    """The attachment's schema part, which a sink encodes once per topic."""
    return schema.encode("utf-8")


def attachment_with(frame: Frame, schema: bytes) -> bytes:
    """`attachment_for(frame)` with its schema part already encoded."""
    return _LOG_TIME.pack(frame.log_time_ns) + schema


def parse_attachment(data: bytes) -> tuple[int, str]:
    """(log_time_ns, schema); ValueError when the bytes are not a cosim frame attachment."""
    if len(data) < _LOG_TIME.size + 1:
        raise ValueError("attachment too short for log_time_ns + schema")
    (log_time_ns,) = _LOG_TIME.unpack_from(data)
    return log_time_ns, data[_LOG_TIME.size :].decode("utf-8")


def frame_from_sample(sample: zenoh.Sample) -> tuple[str, Frame] | None:
    """(run_id, Frame) for a cosim frame sample; None for anything else (ctl, lock-step, …)."""
    where = split_key(str(sample.key_expr))
    if where is None or sample.attachment is None or sample.kind != zenoh.SampleKind.PUT:
        return None
    try:
        log_time_ns, schema = parse_attachment(sample.attachment.to_bytes())
        data = codec.decode(sample.payload.to_bytes())
    except ValueError:  # json errors are ValueErrors too
        return None
    run_id, topic = where
    return run_id, Frame(topic, schema, log_time_ns, data)
