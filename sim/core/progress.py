"""Progress from inside a stage: a kind's problem building its NLP step by step, IPOPT's
iterations. The runner binds its progress display for the stage (`reporting`); code deep in
a kind or the optimiser calls `report` without being handed a callback through every layer
(nothing is shown when no display is bound)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar

Progress = Callable[[str, int, int], None]
_current: ContextVar[Progress | None] = ContextVar("cosim_progress", default=None)


@contextmanager
def reporting(progress: Progress) -> Iterator[None]:
    """`report` calls go to `progress(stage, done, total)` inside the block."""
    token = _current.set(progress)
    try:
        yield
    finally:
        _current.reset(token)


def report(stage: str, done: int, total: int) -> None:
    """`done` of `total` of `stage` (e.g. "ipopt", 12, 30); ignored when nothing is bound."""
    progress = _current.get()
    if progress is not None:
        progress(stage, done, total)
