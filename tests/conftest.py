"""Fixtures shared by the Zenoh tests: a real in-process router on a free loopback port."""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from bridge.zenoh_session import open_client, open_router

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
#: the budget of the shared per-scenario runs; each kind's own smoke settings come after
TINY = ["ga.population=16", "ga.generations=6", "refine.solutions=1", "verify.solutions=1"]


def every_scenario() -> list:
    """`scenarios/*.yaml` as parameters, each in an xdist group of its own name, so the tests
    that read one scenario's shared run (`tiny_run`) are given to the same worker."""
    return [pytest.param(p, id=p.stem, marks=pytest.mark.xdist_group(p.stem)) for p in SCENARIOS]


def tiny_overrides(path: Path) -> list[str]:
    """A tiny budget, then the kind's own quick settings (its KindSpec's smoke overrides)."""
    from sim.core import registry
    from sim.core.scenario import load_scenario

    return TINY + list(registry.spec(load_scenario(path).kind).smoke)


@pytest.fixture(scope="session")
def tiny_watched(tmp_path_factory):
    """`tiny_watched(path)`: one complete run of a scenario (MCAP, .rrd, pictures) at the tiny
    budget, with every `simulate()` watched as `cosim check` does
    (`tools.kind_check.WatchedRun`), made the first time a test asks. The registry's
    contract test checks each kind's example on it; `tiny_run` hands it to the tests that
    only read a run."""
    from sim.core.scenario import load_scenario
    from tools.kind_check import watched_run
    from tools.runner import RunOptions

    runs: dict[Path, object] = {}

    def get(path: Path):
        path = Path(path)
        if path not in runs:
            out = tmp_path_factory.mktemp(path.stem) / "run"
            config = load_scenario(path, tiny_overrides(path))
            runs[path] = watched_run(config, RunOptions(out=out, overrides=tiny_overrides(path)))
        return runs[path]

    return get


@pytest.fixture(scope="session")
def tiny_run(tiny_watched):
    """`tiny_run(path)`: the `tiny_watched` run's `RunOutcome`, shared by every test that
    only reads it (the run contract, replay --verify, the Rerun blueprint). Tests that change
    a run folder copy it first."""

    def get(path: Path):
        run = tiny_watched(path)
        if run.error is not None:
            raise run.error
        return run.outcome

    return get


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


def wait_until(predicate: Callable[[], bool], timeout_s: float = 120.0) -> bool:
    """Poll `predicate` every 20 ms until it holds or `timeout_s` passes."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def wait_routed(session, key: str, timeout_s: float = 120.0) -> bool:
    """Wait until the router knows a subscriber (on another session) for `key`: a publisher
    declared on `session` reports it as matching. Replaces "sleep until the subscription has
    reached the router"."""
    probe = session.declare_publisher(key)
    try:
        return wait_until(lambda: probe.matching_status.matching, timeout_s)
    finally:
        probe.undeclare()


#: the modules whose tests take longest (whole runs in child processes, several at once):
#: handed out first, heaviest first, so that no worker is left with one of them at the end
FIRST = (
    "tests/tools/test_interrupt.py",
    "tests/test_kinds.py",
    "tests/tools/test_sweep_dask_faults.py",
    "tests/tools/test_ctrl_c_twice.py",
    "tests/bridge/test_cosim_schemas.py",
    "tests/tools/test_cli_zenoh.py",
    "tests/tools/test_sweep_failures.py",
    "tests/tools/test_sweep.py",
    "tests/test_kinds_lockstep.py",
)


def pytest_collection_modifyitems(config, items) -> None:
    """Order the tests for pytest-xdist, which hands them out in collection order
    (`--no-loadscope-reorder` in addopts): the modules of FIRST, then every other module with
    a slow test, then the rest, so the fast tests fill the end of every worker evenly. A
    module's tests stay together and in order (its module fixtures are made once)."""
    first: dict[str, int] = {}
    slow: set[str] = set()
    for item in items:
        module = item.nodeid.split("::", 1)[0]
        first.setdefault(module, len(first))
        if item.get_closest_marker("slow") is not None:
            slow.add(module)

    def rank(module: str) -> tuple[int, int]:
        if module in FIRST:
            return (0, FIRST.index(module))
        return (1 if module in slow else 2, first[module])

    items.sort(key=lambda item: rank(item.nodeid.split("::", 1)[0]))
