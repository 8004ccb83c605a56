"""The one frame type every producer emits and every sink consumes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

Timeline = Literal["sim_time", "generation"]


@dataclass(frozen=True, slots=True)
class Frame:
    """One time-stamped JSON message.

    `topic` is the MCAP topic (leading slash) and, without the slash, the Zenoh key suffix.
    `log_time_ns` is simulated time in nanoseconds for sim frames and the generation index for
    frames on `/optim/...` topics (see `timeline_of`). `data` must be JSON-serialisable.
    """

    topic: str
    schema: str
    log_time_ns: int
    data: dict[str, Any]

    @property
    def timeline(self) -> Timeline:
        return timeline_of(self.topic)


def timeline_of(topic: str) -> Timeline:
    """Optimisation topics run on the `generation` timeline, everything else on `sim_time`."""
    return "generation" if topic.startswith("/optim/") else "sim_time"


def seconds_to_ns(t: float) -> int:
    """Simulated seconds to integer nanoseconds, rounded (deterministic across runs)."""
    return round(t * 1e9)
