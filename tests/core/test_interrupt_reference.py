"""The Ctrl-C state machine of sim.core.interrupt, driven by real SIGINTs sent to this process
(pytest runs tests in the main thread, where the handler lives): the first signal inside
`deferred()` only sets the flag, the second raises at once, and leaving the outermost block
puts the previous handler back."""

from __future__ import annotations

import signal
import threading

import pytest

from sim.core import interrupt


def ctrl_c() -> None:
    """A real SIGINT to this process; Python runs its handler before raise_signal returns."""
    signal.raise_signal(signal.SIGINT)


def first_ctrl_c() -> None:
    """A SIGINT that must only be recorded (a KeyboardInterrupt escaping would stop pytest
    itself instead of failing the test)."""
    try:
        ctrl_c()
    except KeyboardInterrupt as exc:
        raise AssertionError("the first Ctrl-C raised instead of setting the flag") from exc


@pytest.fixture(autouse=True)
def own_handler():
    """Each test starts from a known previous handler and leaves the suite's one in place."""

    def previous(signum, frame):
        raise AssertionError("the previous SIGINT handler ran inside deferred()")

    suite = signal.signal(signal.SIGINT, previous)
    interrupt.discard()
    yield previous
    signal.signal(signal.SIGINT, suite)
    interrupt.discard()


def test_first_ctrl_c_sets_the_flag_and_the_second_raises_at_once(own_handler) -> None:
    """First SIGINT: flag set, no exception; second: a plain KeyboardInterrupt right there."""
    reached_after_first = False
    with pytest.raises(KeyboardInterrupt) as second, interrupt.deferred():
        assert signal.getsignal(signal.SIGINT) is not own_handler
        assert not interrupt.requested()
        first_ctrl_c()
        reached_after_first = True
        assert interrupt.requested()
        ctrl_c()
        raise AssertionError("the second Ctrl-C did not stop at once")  # pragma: no cover
    assert reached_after_first
    # raised by the handler, not by a safe point (that would be Interrupted)
    assert type(second.value) is KeyboardInterrupt
    assert signal.getsignal(signal.SIGINT) is own_handler
    assert not interrupt.requested()


def test_a_pending_request_is_raised_where_the_block_ends(own_handler) -> None:
    """One Ctrl-C that met no safe point is raised as Interrupted when the block ends."""
    with pytest.raises(interrupt.Interrupted) as stopped, interrupt.deferred():
        first_ctrl_c()
    assert str(stopped.value) == "interrupted"
    assert isinstance(stopped.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGINT) is own_handler
    assert not interrupt.requested()  # the next run starts clean


def test_check_is_the_safe_point_and_names_where(own_handler) -> None:
    """check() passes while nothing was asked, then raises Interrupted naming the place."""
    with interrupt.deferred():
        interrupt.check("GA")  # nothing asked: no exception
        first_ctrl_c()
        with pytest.raises(interrupt.Interrupted, match=r"^interrupted \(GA\)$"):
            interrupt.check("GA")
        with pytest.raises(interrupt.Interrupted, match=r"^interrupted$"):
            interrupt.check()
        interrupt.discard()  # the run completed anyway
        assert not interrupt.requested()
    assert signal.getsignal(signal.SIGINT) is own_handler


def test_interrupted_says_where_or_nothing() -> None:
    """The safe point's exception is a KeyboardInterrupt whose text names the place if given."""
    assert str(interrupt.Interrupted()) == "interrupted"
    assert str(interrupt.Interrupted("pictures")) == "interrupted (pictures)"
    assert isinstance(interrupt.Interrupted(), KeyboardInterrupt)


def test_request_outside_deferred_raises_at_once() -> None:
    """With no deferred block a stop request is an ordinary KeyboardInterrupt, not a flag."""
    with pytest.raises(KeyboardInterrupt) as info:
        interrupt.request()
    assert type(info.value) is KeyboardInterrupt
    assert not interrupt.requested()


def test_request_twice_inside_raises_the_second_time() -> None:
    """request() (what SIGTERM handlers call) follows the same first/second rule as SIGINT."""
    with pytest.raises(KeyboardInterrupt) as info, interrupt.deferred():
        try:
            interrupt.request()
        except KeyboardInterrupt as exc:
            raise AssertionError("the first request raised") from exc
        assert interrupt.requested()
        interrupt.request()
    assert type(info.value) is KeyboardInterrupt


def test_an_exception_leaving_the_block_is_kept_and_the_handler_restored(own_handler) -> None:
    """A failure inside the block propagates as itself (not as Interrupted), handler restored,
    flag cleared."""
    with pytest.raises(ZeroDivisionError), interrupt.deferred():
        first_ctrl_c()
        _ = 1 / 0
    assert signal.getsignal(signal.SIGINT) is own_handler
    assert not interrupt.requested()


def test_a_clean_block_restores_the_handler_and_raises_nothing(own_handler) -> None:
    """No Ctrl-C: the block ends quietly and SIGINT goes to the previous handler again."""
    with interrupt.deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is own_handler
    with pytest.raises(AssertionError, match="previous SIGINT handler ran"):
        ctrl_c()  # really delivered to the previous handler


def test_a_stale_flag_is_cleared_when_a_block_starts() -> None:
    """A request left from before (e.g. a late one nobody discarded) does not stop a new run."""
    interrupt._flag.set()
    with interrupt.deferred():
        assert not interrupt.requested()
        interrupt.check("start")


def test_nested_blocks_share_the_outermost(own_handler) -> None:
    """An inner block neither restores the handler nor raises the pending request; the
    outermost does, once."""
    outer_handler = None
    with pytest.raises(interrupt.Interrupted), interrupt.deferred():
        outer_handler = signal.getsignal(signal.SIGINT)
        with interrupt.deferred():
            assert signal.getsignal(signal.SIGINT) is outer_handler
            first_ctrl_c()  # first: only the flag
        # the inner block ended without raising and kept the deferral
        assert signal.getsignal(signal.SIGINT) is outer_handler
        assert interrupt.requested()
        with interrupt.deferred():
            pass
        assert interrupt.requested()
    assert outer_handler is not own_handler
    assert signal.getsignal(signal.SIGINT) is own_handler


def test_second_ctrl_c_in_an_inner_block_raises_at_once(own_handler) -> None:
    """The depth counts nested blocks: after an inner block the second Ctrl-C still raises."""
    with pytest.raises(KeyboardInterrupt) as info, interrupt.deferred():
        with interrupt.deferred():
            pass
        with interrupt.deferred():
            first_ctrl_c()
            ctrl_c()
    assert type(info.value) is KeyboardInterrupt
    assert signal.getsignal(signal.SIGINT) is own_handler


def test_inner_block_leaves_the_depth_as_it_was() -> None:
    """After nested blocks close, request() raises at once again (depth back to 0)."""
    with interrupt.deferred():
        with interrupt.deferred():
            assert interrupt._depth == 2
        assert interrupt._depth == 1
    assert interrupt._depth == 0
    with pytest.raises(KeyboardInterrupt):
        interrupt.request()


def test_outside_the_main_thread_deferred_does_nothing(own_handler) -> None:
    """Signal handlers exist only in the main thread: a worker's block changes nothing."""
    seen: dict[str, object] = {}

    def worker() -> None:
        try:
            with interrupt.deferred():
                seen["depth"] = interrupt._depth
                seen["handler"] = signal.getsignal(signal.SIGINT)
                interrupt.check("worker")  # nothing requested
            seen["requested"] = interrupt.requested()
        except BaseException as exc:  # pragma: no cover - reported below
            seen["error"] = exc

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join(60)
    assert "error" not in seen, seen
    assert seen == {"depth": 0, "handler": own_handler, "requested": False}
    assert signal.getsignal(signal.SIGINT) is own_handler


def test_a_worker_block_inside_the_main_block_keeps_the_main_depth(own_handler) -> None:
    """A worker thread's block while the main thread defers neither ends the deferral nor
    counts as nesting."""
    with pytest.raises(interrupt.Interrupted), interrupt.deferred():
        errors: list[BaseException] = []

        def worker() -> None:
            try:
                with interrupt.deferred():
                    pass
            except BaseException as exc:  # pragma: no cover
                errors.append(exc)

        thread = threading.Thread(target=worker)
        thread.start()
        thread.join(60)
        assert not errors and interrupt._depth == 1
        first_ctrl_c()  # still deferred: only the flag
        assert interrupt.requested()
    assert signal.getsignal(signal.SIGINT) is own_handler


def test_a_deferred_ctrl_c_is_told_once_and_a_removed_notice_hears_nothing(own_handler) -> None:
    """The CLI says "stopping..." at the first Ctrl-C: notices run once, when it is deferred
    (not for the second, which raises), and one removed is not called."""
    heard: list[str] = []
    remove_a = interrupt.on_request(lambda: heard.append("a"))
    remove_b = interrupt.on_request(lambda: heard.append("b"))
    remove_b()
    remove_b()  # removing twice is harmless
    try:
        with pytest.raises(KeyboardInterrupt), interrupt.deferred():
            first_ctrl_c()
            assert heard == ["a"]
            ctrl_c()
        assert heard == ["a"]
    finally:
        remove_a()
    with pytest.raises(KeyboardInterrupt), interrupt.deferred():
        first_ctrl_c()
        ctrl_c()
    assert heard == ["a"]
