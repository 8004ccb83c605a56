"""Fixtures shared by the Zenoh tests: a real in-process router on a free loopback port."""

from __future__ import annotations

import signal
import time
from collections.abc import Callable

import pytest

from bridge.zenoh_session import open_client, open_router


def pytest_configure(config) -> None:
    """Tests stop their child processes with SIGINT (Ctrl-C). A shell that starts the suite
    in the background (`pytest &` in a script) hands it SIGINT ignored, which every child
    would inherit and so never stop: give the suite Python's own handler back, and its
    children the default one."""
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def router():
    opened = open_router()
    yield opened
    opened.close()


def router_and_two_sessions():
    """A router and two client sessions on it (simulation side, agent side), closed after."""
    router = open_router()
    sim, agents = open_client(router.endpoint), open_client(router.endpoint)
    yield sim.session, agents.session
    sim.close()
    agents.close()
    router.close()


def wait_until(predicate: Callable[[], bool], timeout_s: float = 60.0) -> bool:
    """Poll `predicate` every 20 ms until it holds or `timeout_s` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def wait_routed(session, key: str, timeout_s: float = 60.0) -> bool:
    """Wait until the router knows a subscriber (on another session) for `key`: a publisher
    declared on `session` reports it as matching. Replaces "sleep until the subscription has
    reached the router"."""
    probe = session.declare_publisher(key)
    try:
        return wait_until(lambda: probe.matching_status.matching, timeout_s)
    finally:
        probe.undeclare()
