"""`cosim serve` over a real router: control queryables, hostile input, worker processes."""

import os
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest

from bridge import zenoh_wire
from bridge.mcap_read import is_complete, read_frames
from bridge.replay import frames_equal
from bridge.zenoh_ctl import (
    ControlError,
    cancel_run,
    list_scenarios,
    request,
    run_status,
    submit_run,
    wait_for_run,
)
from bridge.zenoh_session import open_client, open_router
from tests.conftest import wait_routed, wait_until
from tools.serve import Caps, Server

pytestmark = pytest.mark.xdist_group("test_serve")  # one worker: module fixtures once

ROOT = Path(__file__).resolve().parents[2]
RECT = (ROOT / "scenarios/grasp_form_rectangle.yaml").read_text()


def small(text=RECT, population=20, generations=10, name=None):
    text = text.replace("population: 100", f"population: {population}")
    text = text.replace("generations: 200", f"generations: {generations}")
    text = text.replace("solutions: 4", "solutions: 1")
    if name:
        text = text.replace("name: grasp_form_rectangle", f"name: {name}")
    return text


def make_server(runs_dir):
    opened = open_router()
    srv = Server(
        opened,
        runs_dir=runs_dir,
        scenarios_dir=ROOT / "scenarios",
        max_runs=4,
        caps=Caps(max_evaluations=50_000),
        rerun=False,
        plots=False,
        run_timeout_s=600,  # a cap no test run comes near, even on a loaded machine
    )
    return srv, open_client(opened.endpoint)


@pytest.fixture
def server(tmp_path):
    srv, client = make_server(tmp_path / "runs")
    yield srv, client.session
    client.close()
    srv.close()


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    """One server for the tests that must not start any run (cheaper than one each)."""
    srv, client = make_server(tmp_path_factory.mktemp("runs"))
    yield srv, client.session
    client.close()
    srv.close()


HOSTILE = {
    "oversized": (b"name: x\n" + b"#" * (300 * 1024), "over the 262144 byte cap"),
    "not utf-8": (b"name: \xff\xfe\n", "not UTF-8"),
    "python tag": (
        b"!!python/object/apply:os.system ['touch /tmp/cosim-pwned']\n",
        "YAML tags",
    ),
    "tag in a field": (RECT.replace("seed: 1", "seed: !!python/name:os.system").encode(), "tags"),
    "alias bomb": (
        b"a: &a [1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a]\n"
        b"c: [*b, *b, *b, *b, *b, *b, *b, *b]\n",
        "anchors and aliases",
    ),
    "file path field": (
        RECT.replace("seed: 1", "seed: 1\nout: /etc/cron.d").encode(),
        "out: unknown key",
    ),
    "path as name": (
        RECT.replace("name: grasp_form_rectangle", "name: ../../etc").encode(),
        "name: String should match pattern",
    ),
    "huge budget": (small(population=5000, generations=1000).encode(), "server cap"),
    "over schema cap": (small(population=5000, generations=5000).encode(), "invalid"),
    "refine cap": (
        small().replace("refine:\n  solutions: 1", "refine:\n  solutions: 50").encode(),
        "refine.solutions",
    ),
    "malformed yaml": (b"name: [unclosed\nkind: grasp\n", "invalid"),
    "not a mapping": (b"- 1\n- 2\n", "invalid"),
    "unknown kind": (b"name: x\nkind: rm -rf\n", "invalid"),
    "empty": (b"", "empty request"),
    "deep nesting": (b"a: " + b"[" * 5000 + b"]" * 5000 + b"\n", "nested deeper"),
    "huge simulation": (
        (ROOT / "scenarios/swarm_capture.yaml")
        .read_text()
        .replace("  step: 0.002", "  step: 0.0000001")
        .encode(),
        "integration steps",
    ),
    "endless lock-step wait": (
        (ROOT / "scenarios/swarm_capture.yaml").read_text().encode()
        + b"controller: {kind: zenoh, wait_s: 3600}\n",
        "capped",
    ),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_bad_requests_get_error_replies_and_the_server_stays_up(shared, case):
    srv, session = shared
    payload, expected = HOSTILE[case]
    with pytest.raises(ControlError) as err:
        request(session, "cosim/ctl/run", payload)
    assert expected in str(err.value)
    assert srv.runs == {}
    assert any(r["file"] == "grasp_form_rectangle.yaml" for r in list_scenarios(session))
    assert not os.path.exists("/tmp/cosim-pwned")


def test_selector_parameters_and_unknown_runs_are_refused(shared):
    _, session = shared
    with pytest.raises(ControlError, match="parameters are not accepted"):
        request(session, "cosim/ctl/run?out=/tmp/x", small())
    with pytest.raises(ControlError, match="no run 'nope'"):
        run_status(session, "nope")
    with pytest.raises(ControlError, match="no run"):
        cancel_run(session, "nope")


def test_scenarios_listing(shared):
    _, session = shared
    rows = {r["file"]: r for r in list_scenarios(session)}
    assert rows["grasp_form_rectangle.yaml"]["kind"] == "grasp"
    assert rows["grasp_form_rectangle.yaml"]["description"].startswith("Form closure")


@pytest.mark.slow
def test_four_concurrent_runs_keep_their_frames_apart(server):
    _srv, session = server
    seen: dict[str, list] = defaultdict(list)

    def on_sample(sample):
        found = zenoh_wire.frame_from_sample(sample)
        if found:
            seen[found[0]].append(found[1])

    sub = session.declare_subscriber("cosim/**", on_sample)
    assert wait_routed(_srv.opened.session, "cosim/probe/x")
    names = [f"run{k}" for k in range(4)]
    ids = [submit_run(session, small(name=n, generations=8 + k)) for k, n in enumerate(names)]
    assert len(set(ids)) == 4
    statuses = [wait_for_run(session, i, timeout_s=300) for i in ids]
    assert [s["state"] for s in statuses] == ["ok"] * 4, statuses
    owns = {
        i: list(read_frames(Path(s["run_dir"]) / "recording.mcap"))
        for i, s in zip(ids, statuses, strict=True)
    }
    # the last frames may still be on their way when a run reports done
    assert wait_until(lambda: all(len(seen[i]) >= len(owns[i]) for i in ids), 60)
    sub.undeclare()
    for run_id in ids:
        assert frames_equal(_sorted(owns[run_id]), _sorted(seen[run_id])) is None, run_id
    assert set(seen) == set(ids)  # nothing under any other run id


def _sorted(frames):
    # order per topic is what Zenoh guarantees; group by topic keeping order within each
    return sorted(frames, key=lambda f: f.topic)


SUBSCRIBER = """
import sys, time, zenoh
from bridge.zenoh_session import open_client
s = open_client(sys.argv[1]).session
s.declare_subscriber("cosim/**", lambda smp: (print("got", flush=True), time.sleep(0.05)))
time.sleep(120)
"""


@pytest.mark.slow
def test_subscriber_killed_and_worker_killed_mid_run(server):
    srv, session = server
    sub = subprocess.Popen(
        [sys.executable, "-c", SUBSCRIBER, srv.opened.endpoint],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        # nothing else subscribes on this router: matching means the child has subscribed
        assert wait_routed(srv.opened.session, "cosim/probe/x", 60)
        run_id = submit_run(session, small(population=40, generations=60, name="victim"))
        # 60 times the victim's evaluations, so still running when it is killed (the GA is
        # vectorised: 50,000 evaluations could end before the victim's checks were done)
        srv.caps = Caps(max_evaluations=1_000_000)
        doomed = submit_run(session, small(population=100, generations=1500, name="doomed"))
        assert sub.stdout.readline().strip() == "got"  # it is receiving frames mid-run
        sub.kill()  # SIGKILL: the router drops its link
        status = wait_for_run(session, run_id, timeout_s=300)
        assert status["state"] == "ok", status
        mcap = Path(status["run_dir"]) / "recording.mcap"
        assert is_complete(mcap)
        # now crash the other worker outright: its run fails, the server answers on
        deadline = time.monotonic() + 120
        while run_status(session, doomed)["pid"] is None and time.monotonic() < deadline:
            time.sleep(0.1)
        os.kill(run_status(session, doomed)["pid"], signal.SIGKILL)
        failed = wait_for_run(session, doomed, timeout_s=180)
        assert failed["state"] == "failed" and "-9" in failed["error"], failed
        assert list_scenarios(session)
    finally:
        sub.kill()
        sub.wait()


@pytest.mark.slow
def test_cancel_a_running_and_a_queued_run(tmp_path):
    opened = open_router()
    srv = Server(opened, runs_dir=tmp_path / "runs", max_runs=1, rerun=False, plots=False)
    client = open_client(opened.endpoint)
    try:
        long = small(population=100, generations=1500, name="long")
        srv.caps = Caps(max_evaluations=1_000_000)
        first = submit_run(client.session, long)
        second = submit_run(client.session, long)
        assert run_status(client.session, second)["state"] == "queued"
        assert cancel_run(client.session, second)["state"] == "cancelled"
        deadline = time.monotonic() + 120
        while run_status(client.session, first)["progress"].get("ga") is None:
            assert time.monotonic() < deadline
            time.sleep(0.1)
        cancel_run(client.session, first)
        status = wait_for_run(client.session, first, timeout_s=180)
        assert status["state"] == "cancelled", status
        assert status["run_dir"].endswith(".partial")
    finally:
        client.close()
        srv.close()
