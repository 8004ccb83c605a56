"""What other programs see on the Zenoh wire: the attachment's bytes, the encodings of run
facts and control replies, the `@` chunks `cosim/**` does not match, the runs listing."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
import zenoh
from typer.testing import CliRunner

from bridge import zenoh_ctl, zenoh_wire
from bridge.zenoh_ctl import ControlError, cancel_run, list_runs, request, submit_run
from bridge.zenoh_session import open_client, open_router
from bridge.zenoh_sink import ZenohSink
from sim.core.frames import Frame
from tests.conftest import wait_routed, wait_until
from tools import cli
from tools.serve import Server

pytestmark = pytest.mark.xdist_group("test_zenoh_labels")
ROOT = Path(__file__).resolve().parents[2]
FACTS = {"scenario.yaml": b"name: x\nkind: grasp\n", "object.json": b'{"outline": []}'}


@pytest.fixture
def pair():
    router = open_router()
    client = open_client(router.endpoint)
    yield router.session, client.session
    client.close()
    router.close()


def _collect(session: zenoh.Session, key: str) -> tuple[list[zenoh.Sample], object]:
    got: list[zenoh.Sample] = []
    lock = threading.Lock()

    def on(sample: zenoh.Sample) -> None:
        with lock:
            got.append(sample)

    return got, session.declare_subscriber(key, on)


def test_frame_attachment_is_log_time_le_int64_then_schema(pair):
    pub, sub = pair
    got, s = _collect(sub, "cosim/**")
    assert wait_routed(pub, "cosim/r1/grasp/state")
    with ZenohSink(pub, "r1", liveliness=False) as sink:
        sink.write(Frame("/grasp/state", "cosim.GraspState", 1_500_000_000, {"t": 1.5}))
        assert wait_until(lambda: len(got) == 1, 30)
    sample = got[0]
    # 1.5e9 = 0x59682F00, little-endian in 8 bytes, then the schema name's UTF-8
    assert sample.attachment.to_bytes() == b"\x00\x2f\x68\x59\x00\x00\x00\x00cosim.GraspState"
    assert str(sample.key_expr) == "cosim/r1/grasp/state"
    assert str(sample.encoding) == "application/json;cosim.GraspState"
    assert json.loads(sample.payload.to_bytes()) == {"t": 1.5}
    s.undeclare()


def test_run_facts_are_labelled_and_cosim_star_star_misses_the_at_chunks(pair):
    pub, sub = pair
    everything, s1 = _collect(sub, "cosim/**")
    facts, s2 = _collect(sub, "cosim/@run/**")
    assert wait_routed(pub, "cosim/@run/r2/scenario.yaml")
    assert wait_routed(pub, "cosim/r2/log")
    with ZenohSink(pub, "r2", liveliness=False) as sink:
        sink.announce({"kind": "grasp"}, FACTS)
        sink.write(Frame("/log", "foxglove.Log", 0, {"message": "hi"}))
        assert wait_until(lambda: len(facts) == 3 and len(everything) >= 1, 30)
        labels = {str(f.key_expr).rsplit("/", 1)[1]: str(f.encoding) for f in facts}
        assert labels == {
            "scenario.yaml": "application/yaml",
            "object.json": "application/json",
            "metadata.json": "application/json",
        }
        # a recorder that joins late queries them: the replies are labelled too
        replies = [r.ok for r in sub.get(zenoh_wire.facts_key("r2"), timeout=10.0)]
        asked = {str(r.key_expr).rsplit("/", 1)[1]: str(r.encoding) for r in replies}
        assert asked == labels
    # `cosim/**` saw the frame but none of the facts under the `@run` chunk
    assert [str(x.key_expr) for x in everything] == ["cosim/r2/log"]
    s1.undeclare()
    s2.undeclare()


def test_fact_encoding_by_name():
    assert str(zenoh_wire.fact_encoding("scenario.yaml")) == "application/yaml"
    assert str(zenoh_wire.fact_encoding("metadata.json")) == "application/json"
    assert str(zenoh_wire.fact_encoding("terrain.npz")) == "application/octet-stream"


@pytest.mark.slow
def test_control_replies_are_json_and_runs_hide_server_paths_and_pids(tmp_path):
    opened = open_router()
    runs_dir = tmp_path / "runs"
    # max_runs=0: every submitted run stays queued, so nothing is simulated here
    srv = Server(opened, runs_dir=runs_dir, scenarios_dir=ROOT / "scenarios", max_runs=0)
    client = open_client(opened.endpoint)
    try:
        session = client.session
        replies = list(session.get(zenoh_ctl.SCENARIOS, timeout=10.0))
        assert str(replies[0].ok.encoding) == "application/json"
        errs = list(session.get(f"{zenoh_ctl.STATUS}/nope", timeout=10.0))
        assert errs[0].err is not None and str(errs[0].err.encoding) == "application/json"
        with pytest.raises(ControlError, match="no run"):
            request(session, f"{zenoh_ctl.STATUS}/nope")
        text = (ROOT / "scenarios/grasp_form_rectangle.yaml").read_text()
        run_id = submit_run(session, text)
        listed = list_runs(session)
        assert [r["run_id"] for r in listed] == [run_id]
        entry = listed[0]
        assert "pid" not in entry
        assert not Path(entry["run_dir"]).is_absolute() and str(tmp_path) not in json.dumps(listed)
        assert (runs_dir / entry["run_dir"]).name in (run_id, run_id + ".partial")
        assert entry["state"] == "queued"
        raw = next(iter(session.get(zenoh_ctl.RUNS, timeout=10.0))).ok
        assert str(raw.encoding) == "application/json"
        # `cosim status` lists it from this reply
        shown = CliRunner().invoke(cli.app, ["status", "--connect", opened.endpoint])
        assert shown.exit_code == 0 and run_id in shown.output and "queued" in shown.output
        assert cancel_run(session, run_id)["state"] == "cancelled"
    finally:
        client.close()
        srv.close()
