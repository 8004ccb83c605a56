"""The live viewer against a real router: a real run and a synthetic one, saved to .rrd files."""

from __future__ import annotations

import threading
import time
from collections import Counter
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from bridge.zenoh_session import open_client
from bridge.zenoh_sink import ZenohSink
from tests.conftest import wait_routed, wait_until
from tools import synthetic
from tools.runner import RunOptions, run_scenario
from tools.viewer import ViewerStats, view

ROOT = Path(__file__).resolve().parents[2]
TINY = ["ga.population=16", "ga.generations=6", "refine.solutions=1", "verify.solutions=1"]


class Viewer:
    """`view()` in a thread, saving to `save`."""

    def __init__(self, router, save: Path, keyexpr: str = "cosim/**") -> None:
        endpoint = router.endpoint
        self.stop = threading.Event()
        self.ready = threading.Event()
        self.stats = ViewerStats()
        self.result: ViewerStats | None = None
        self.error: BaseException | None = None

        def target() -> None:
            try:
                self.result = view(
                    endpoint,
                    keyexpr,
                    save=save,
                    stop=self.stop,
                    ready=self.ready,
                    stats=self.stats,
                )
            except BaseException as exc:
                self.error = exc

        self.thread = threading.Thread(target=target, daemon=True)
        self.thread.start()
        assert self.ready.wait(120), "the viewer did not subscribe"
        # the router's own session sees the viewer's subscription once it has arrived
        assert wait_routed(router.session, keyexpr.replace("**", "probe"))

    def finish(self) -> ViewerStats:
        self.stop.set()
        self.thread.join(60)
        assert not self.thread.is_alive(), "the viewer did not stop"
        if self.error is not None:
            raise self.error
        assert self.result is self.stats
        return self.result


def rrd_summary(path: Path) -> tuple[str, set[str], set[str]]:
    reader = RrdReader(str(path))
    (recording,) = reader.recordings()
    chunks = list(reader.stream())
    return (
        recording.recording_id,
        {c.entity_path for c in chunks},
        {t for c in chunks for t in c.timeline_names},
    )


@pytest.mark.slow
def test_live_run_viewed_and_saved_per_run(router, tmp_path: Path) -> None:
    save = tmp_path / "live.rrd"
    viewer = Viewer(router, save)
    pub = open_client(router.endpoint)
    try:
        real = ZenohSink(pub.session, "grasp-live-1")
        options = RunOptions(
            out=tmp_path / "run",
            overrides=TINY,
            mcap=False,
            rerun=False,
            plots=False,
            extra_sinks=[real],
        )
        run_scenario(ROOT / "scenarios/grasp_form_rectangle.yaml", options)
        assert real.frames_published > 50 and real.errors == 0
        assert wait_until(lambda: viewer.stats.frames.get("grasp-live-1") == real.frames_published)
        assert save.exists()  # one run so far: written to `save` itself

        other = list(synthetic.run(120, 10))
        with ZenohSink(pub.session, "synthetic-2") as sink:
            for frame in other:
                sink.write(frame)
        # a non-frame sample on the same key space is skipped, not drawn
        pub.session.put("cosim/ctl/status/x", b"not a frame")
        assert wait_until(lambda: viewer.stats.frames.get("synthetic-2") == len(other))
        assert wait_until(lambda: viewer.stats.skipped >= 1)
    finally:
        stats = viewer.finish()
        pub.close()

    assert stats.stopped_by == "stop" and stats.errors == [] and stats.dropped == 0
    assert stats.frames == {"grasp-live-1": real.frames_published, "synthetic-2": len(other)}
    # two runs: each recording in its own file named after the run, the first one renamed
    first, second = tmp_path / "live-grasp-live-1.rrd", tmp_path / "live-synthetic-2.rrd"
    assert stats.paths == {"grasp-live-1": first, "synthetic-2": second}
    assert not save.exists() and first.exists() and second.exists()

    rid, paths, timelines = rrd_summary(first)
    assert rid == "grasp-live-1"
    assert {"sim_time", "generation"} <= timelines
    assert any(p.startswith("/world") for p in paths)
    assert any(p.startswith("/optim/objectives") for p in paths)
    assert any(p.startswith("/grasp/state") for p in paths)
    # the solutions are drawn in the Pareto chart (simulated ones in their outcome's layer)
    layers = ("/refined", "/passed", "/failed", "/simulated")
    assert any(p.startswith("/optim/pareto/") and p.endswith(layers) for p in paths)

    rid, paths, timelines = rrd_summary(second)
    assert rid == "synthetic-2"
    assert "/world/fingers/spheres" in paths
    assert not any(p.endswith(layers) for p in paths)  # only the real run has them


def test_duration_stop_with_nothing_published(router, tmp_path: Path) -> None:
    t = time.monotonic()
    stats = view(router.endpoint, save=tmp_path / "none.rrd", duration_s=0.5)
    assert time.monotonic() - t >= 0.5  # it watched for the whole duration, then stopped
    assert stats.stopped_by == "duration" and stats.frames == {} and stats.paths == {}


def test_frame_counts_match_what_the_sink_wrote(router, tmp_path: Path) -> None:
    """Rows in the .rrd come from exactly the frames sent (one run, one file, `save` itself)."""
    save = tmp_path / "one.rrd"
    viewer = Viewer(router, save, "cosim/only-1/**")
    pub = open_client(router.endpoint)
    frames = list(synthetic.run(200, 10))
    try:
        with ZenohSink(pub.session, "only-1") as sink, ZenohSink(pub.session, "ignored") as other:
            for frame in frames:
                sink.write(frame)
                other.write(frame)  # outside the key expression: never seen
        assert wait_until(lambda: viewer.stats.total_frames == len(frames))
    finally:
        stats = viewer.finish()
        pub.close()
    assert stats.frames == {"only-1": len(frames)} and stats.paths == {"only-1": save}
    rid, _, _ = rrd_summary(save)
    assert rid == "only-1"
    state_topics = Counter(f.topic for f in frames)["/grasp/state"]
    rows = sum(
        c.num_rows
        for c in RrdReader(str(save)).stream()
        if c.entity_path == "/grasp/state/t" and not c.is_static  # static: the series style
    )
    assert rows == state_topics
