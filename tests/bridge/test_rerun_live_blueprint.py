"""A live Rerun viewer gets the blueprint (camera on the robot, layout) early in the run, not
only when the recording closes (issue 23): `RerunSink(early_blueprint=True)`, which
`cosim view` uses, sends one once the kind's `/views` and the scene are known and again at
the end. Frames of a real rover run (3D, a camera following the robot); the stream is read
back with Rerun's own reader, cut where the run is only half simulated."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.mcap_read import read_frames
from bridge.rerun_sink import RerunSink
from bridge.zenoh_session import open_client
from bridge.zenoh_sink import ZenohSink
from sim.core.frames import Frame
from tests.bridge.test_rerun_blueprint import blueprint
from tests.conftest import tiny_overrides, wait_routed, wait_until
from tools.runner import RunOptions, run_scenario
from tools.viewer import ViewerStats, view

ROOT = Path(__file__).resolve().parents[2]
ROVER = ROOT / "scenarios/rover_hills.yaml"

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("rover_live_blueprint")]


@pytest.fixture(scope="module")
def rover_frames(tmp_path_factory) -> list[Frame]:
    out = tmp_path_factory.mktemp("rover") / "run"
    options = RunOptions(out=out, overrides=tiny_overrides(ROVER), rerun=False, plots=False)
    run = run_scenario(ROVER, options)
    return list(read_frames(run.run_dir / "recording.mcap"))


def _halfway(frames: list[Frame]) -> int:
    """Index of the scene frame half way through the simulation."""
    scenes = [i for i, f in enumerate(frames) if f.topic == "/scene"]
    assert len(scenes) > 10, "the run drew too little to cut it in half"
    return scenes[len(scenes) // 2]


def _segment(stream, to: Path) -> Path:
    """What the stream sent since the last read, as a readable .rrd of its own."""
    data = stream.read(flush=True)
    to.write_bytes(data or b"")
    return to


def test_the_blueprint_arrives_half_way_and_again_at_the_end(rover_frames, tmp_path) -> None:
    streams: list = []
    sink = RerunSink(
        Path("rover.live"),
        recording_id="rover-live",
        early_blueprint=True,
        target=lambda rec: streams.append(rec.binary_stream()),
    )
    half = _halfway(rover_frames)
    for frame in rover_frames[:half]:
        sink.write(frame)
    sink.rec.flush()
    early = _segment(streams[0], tmp_path / "early.rrd")
    assert len(RrdReader(early).blueprints()) == 1, "no blueprint before half the run"
    views, timeline, tabs = blueprint(early)
    scene = [v for v in views if v.name == "scene"]
    assert [v.kind for v in scene] == ["3D"], views  # the scene view, with its eye on the rover
    assert timeline == "sim_time" and tabs[0].startswith("simulation")
    for frame in rover_frames[half:]:
        sink.write(frame)
    sink.close()
    late = _segment(streams[0], tmp_path / "late.rrd")
    assert len(RrdReader(late).blueprints()) == 1, "the blueprint was not sent again at the end"
    final, _, final_tabs = blueprint(late)
    assert "scene" in {v.name for v in final}
    assert final_tabs[0] == tabs[0]


def test_a_run_watched_with_cosim_view_save_gets_both_blueprints(
    router, rover_frames, tmp_path
) -> None:
    save, stop, ready = tmp_path / "live.rrd", threading.Event(), threading.Event()
    stats = ViewerStats()
    viewer = threading.Thread(
        target=view,
        args=(router.endpoint,),
        kwargs=dict(save=save, stop=stop, ready=ready, stats=stats),
        daemon=True,
    )
    viewer.start()
    assert ready.wait(120) and wait_routed(router.session, "cosim/probe")
    pub = open_client(router.endpoint)
    try:
        with ZenohSink(pub.session, "rover-view-1") as sink:
            for frame in rover_frames:
                sink.write(frame)
        assert wait_until(lambda: stats.frames.get("rover-view-1") == len(rover_frames))
    finally:
        stop.set()
        viewer.join(120)
        pub.close()
    assert not viewer.is_alive() and stats.errors == []
    assert len(RrdReader(save).blueprints()) == 2  # the early one and the one at the end
