"""The one JSON encoding of frame data, shared by every sink so MCAP and Zenoh carry equal bytes."""

from __future__ import annotations

import json
from typing import Any

from sim.core.frames import Frame

_ENCODER = json.JSONEncoder(
    ensure_ascii=False, allow_nan=False, sort_keys=True, separators=(",", ":")
)


# The last frame encoded and its bytes: FanOut hands the same frame to every sink in turn, so
# MCAP and Zenoh (and anything else) share one encoding. Frames are immutable by contract.
_last: tuple[Frame | None, bytes] = (None, b"")


def encode(frame: Frame) -> bytes:
    """Compact, key-sorted UTF-8 JSON of `frame.data`: the same data always gives the same bytes.

    NaN and infinity are not JSON; they raise a ValueError naming the frame rather than
    writing a file that strict readers (Foxglove, jsonschema) reject.
    """
    global _last
    cached, data = _last
    if cached is frame:
        return data
    try:
        data = _ENCODER.encode(frame.data).encode("utf-8")
    except ValueError as exc:
        raise ValueError(
            f"frame {frame.topic} at log_time_ns={frame.log_time_ns} has a NaN or infinite "
            f"value; JSON cannot carry it ({exc})"
        ) from exc
    except TypeError as exc:
        raise TypeError(
            f"frame {frame.topic} at log_time_ns={frame.log_time_ns} is not JSON-serialisable "
            f"({exc}); convert numpy values with float()/int()/.tolist()"
        ) from exc
    _last = (frame, data)
    return data


def decode(data: bytes | memoryview) -> dict[str, Any]:
    """Frame data back from its JSON bytes."""
    value = json.loads(bytes(data))
    if not isinstance(value, dict):
        raise ValueError(f"frame data must be a JSON object, got {type(value).__name__}")
    return value
