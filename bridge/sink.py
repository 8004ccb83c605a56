"""The sink contract every frame consumer follows, and a fan-out over several of them."""

from __future__ import annotations

from collections.abc import Iterable
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

from sim.core.frames import Frame


@runtime_checkable
class Sink(Protocol):
    """Anything that takes frames: producers write to one sink and do not care which."""

    def write(self, frame: Frame) -> None: ...

    def close(self) -> None: ...


class ClosesOnExit:
    """`with sink:` closes it at the end of the block, whatever ended it."""

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class FanOut(ClosesOnExit):
    """Writes every frame to each of several sinks, so one run records to MCAP, Rerun and Zenoh.

    `close()` closes every sink even when some raise (a broken viewer must not leave the MCAP
    record unfinished) and re-raises the first error afterwards.
    """

    def __init__(self, sinks: Iterable[Sink]) -> None:
        self.sinks: list[Sink] = list(sinks)
        self._closed = False

    def write(self, frame: Frame) -> None:
        for sink in self.sinks:
            sink.write(frame)

    def announce(self, metadata: dict[str, str], attachments: dict[str, bytes]) -> None:
        """Tell the sinks that stream elsewhere (Zenoh) what the run's MCAP holds besides
        frames: its metadata and attachments. Sinks without `announce` do not need it."""
        for sink in self.sinks:
            announce = getattr(sink, "announce", None)
            if announce is not None:
                announce(metadata, attachments)

    def announce_topics(self, topics: dict[str, str]) -> None:
        """Tell the live sinks (Zenoh, Foxglove) every topic the run will write, with its
        schema, before its first frame, so viewers can announce them all in advance."""
        for sink in self.sinks:
            announce = getattr(sink, "announce_topics", None)
            if announce is not None:
                announce(topics)

    def end(self) -> None:
        """No more frames will come: sinks that finish in the background (the Rerun process)
        start finishing now, while the run does other work; `close()` waits for them."""
        for sink in self.sinks:
            end = getattr(sink, "end", None)
            if end is not None:
                end()

    def hurry(self) -> None:
        """The run was interrupted: sinks that finish in the background (the Rerun process)
        finish now with what they have, so that the user does not wait for them."""
        for sink in self.sinks:
            hurry = getattr(sink, "hurry", None)
            if hurry is not None:
                hurry()

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        errors: list[BaseException] = []
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as exc:  # collected and re-raised below
                errors.append(exc)
        if len(errors) == 1:
            raise errors[0]
        if errors:
            raise ExceptionGroup("several sinks failed to close", errors)
