"""Ctrl-C during a run: a flag checked at safe points, not an exception raised wherever Python
happens to be when the signal is handled.

Why: Python raises KeyboardInterrupt at the next bytecode boundary of the main thread. During
an Exudyn simulation that is the first instruction of a pre-step user function, or a call in
it outside any `try`, so the exception escapes into Exudyn's C++ solver, which prints
"DYNAMIC SOLVER FAILED" and ends in a `ModelError` or a `SystemError ... returned a result
with an exception set`; the run then looked failed instead of interrupted. Raised halfway
through writing a recording, the same exception can cut a record in half.

So while `deferred()` is active, SIGINT only records the request. Safe points ask for it:
`check()` raises KeyboardInterrupt (between generations, refinements, simulations, pictures),
and `sim.core.exudyn_solve.solve_dynamic` makes the pre-step function return False, which
stops the Exudyn solver cleanly, then raises KeyboardInterrupt after the solver returned. A
second Ctrl-C raises at once: the way out of something that reaches no safe point.

Signal handlers exist only in the main thread: elsewhere `deferred()` does nothing and
`requested()` stays False unless `request()` is called (e.g. by a SIGTERM handler).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType

_flag = threading.Event()
_depth = 0  # nesting of deferred() in the main thread
_notices: list[Callable[[], None]] = []  # told once, when a first Ctrl-C is deferred


class Interrupted(KeyboardInterrupt):
    """The KeyboardInterrupt raised at a safe point after a deferred Ctrl-C."""

    def __init__(self, where: str = "") -> None:
        super().__init__(f"interrupted{f' ({where})' if where else ''}")


def requested() -> bool:
    """True once Ctrl-C (or `request()`) asked the current run to stop."""
    return _flag.is_set()


def request() -> None:
    """Ask the run to stop at its next safe point; outside `deferred()`, or asked a second
    time, raise KeyboardInterrupt at once."""
    if _depth == 0 or _flag.is_set():
        raise KeyboardInterrupt
    _flag.set()


def check(where: str = "") -> None:
    """A safe point: raise `Interrupted` if a stop was requested."""
    if _flag.is_set():
        raise Interrupted(where)


def discard() -> None:
    """Forget a request that came too late to matter (the run had completed)."""
    _flag.clear()


def on_request(notice: Callable[[], None]) -> Callable[[], None]:
    """Call `notice()` when a Ctrl-C is deferred (the first one, inside `deferred()`), so a
    user hears at once that the run is stopping; returns a function that removes it."""
    _notices.append(notice)
    return lambda: _notices.remove(notice) if notice in _notices else None


def _handler(signum: int, frame: FrameType | None) -> None:
    request()
    for notice in list(_notices):
        notice()


@contextmanager
def deferred() -> Iterator[None]:
    """Within the block, SIGINT sets the flag instead of raising (main thread only; nested
    blocks share the outermost one). A request still pending when the outermost block ends
    without an exception is raised there, so it is never lost."""
    global _depth
    main = threading.current_thread() is threading.main_thread()
    if not main or _depth > 0:
        if main:
            _depth += 1
        try:
            yield
        finally:
            if main:
                _depth -= 1
        return
    _flag.clear()
    previous = signal.signal(signal.SIGINT, _handler)
    _depth = 1
    try:
        yield
        check()
    finally:
        _depth = 0
        signal.signal(signal.SIGINT, signal.default_int_handler if previous is None else previous)
        _flag.clear()
