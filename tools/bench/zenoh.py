"""Benchmark of the Zenoh stream: throughput, latency, and what streaming costs a run.

    python -m tools.bench.zenoh                 # prints one JSON line

Everything runs in one process over loopback TCP: an in-process router and client sessions,
as `cosim run --zenoh embedded` and `cosim view` use them. Figures:

- messages/s of 1 kB payloads, publisher (`CongestionControl.BLOCK`, reliable) → router →
  subscriber counting in its callback, timed until the last message arrived;
- the same through `ZenohSink` (synthetic run frames, JSON encoded) into the live viewer
  writing a .rrd (`tools.viewer.view`), frames/s end to end;
- latency p50/p99 of 1 kB messages at a moderate rate, the send time (`perf_counter_ns`)
  carried in the payload and read in the subscriber callback;
- wall time of the rectangle form-closure run (default budget, MCAP + Rerun recording, no
  plots) with a `ZenohSink` extra sink (and a subscriber receiving it) against without,
  median of 3 each, and the seconds spent inside `ZenohSink.write` (JSON encoding + put);
- resident memory growth while 120 MB of 20 kB samples go to a subscriber that takes 0.3 ms
  per sample (BLOCK backpressure paces the publisher), from the first quarter to the end.
"""

from __future__ import annotations

import json
import os
import statistics
import struct
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

from bridge.zenoh_session import open_client, open_router
from bridge.zenoh_sink import ZenohSink
from sim.core.scenario import load_scenario
from tools import synthetic
from tools.runner import RunOptions, run_config
from tools.viewer import ViewerStats, view

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "grasp_form_rectangle.yaml"
PAYLOAD = 1024
N_THROUGHPUT = 50_000
N_LATENCY = 2_000
LATENCY_RATE_HZ = 1_000
N_VIEWER_STEPS = 5_000  # synthetic steps: two frames each, plus the generations
_STAMP = struct.Struct("<q")


def _wait(predicate, timeout_s: float = 60.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.001)
    return predicate()


class _Counter:
    def __init__(self) -> None:
        self.n = 0
        self.last_ns = 0

    def __call__(self, _sample: zenoh.Sample) -> None:
        self.n += 1
        self.last_ns = time.perf_counter_ns()


def throughput(endpoint: str) -> float:
    """1 kB messages/s, first put to last delivery."""
    pub, sub = open_client(endpoint), open_client(endpoint)
    try:
        counter = _Counter()
        subscriber = sub.session.declare_subscriber("bench/tp", counter)
        publisher = pub.session.declare_publisher(
            "bench/tp",
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        time.sleep(0.5)  # let the subscription reach the router
        payload = bytes(PAYLOAD)
        for _ in range(1000):  # warm up links and queues
            publisher.put(payload)
        if not _wait(lambda: counter.n == 1000):
            raise RuntimeError(f"warm-up lost messages: {counter.n} of 1000")
        counter.n = 0
        t0 = time.perf_counter_ns()
        for _ in range(N_THROUGHPUT):
            publisher.put(payload)
        if not _wait(lambda: counter.n == N_THROUGHPUT):
            raise RuntimeError(f"lost messages: {counter.n} of {N_THROUGHPUT}")
        rate = N_THROUGHPUT / ((counter.last_ns - t0) / 1e9)
        publisher.undeclare()
        subscriber.undeclare()
        return rate
    finally:
        pub.close()
        sub.close()


def latency(endpoint: str) -> tuple[float, float, float]:
    """(p50, p99, max) one-way latency in ms of 1 kB messages sent at LATENCY_RATE_HZ."""
    pub, sub = open_client(endpoint), open_client(endpoint)
    delays: list[int] = []

    def on_sample(sample: zenoh.Sample) -> None:
        now = time.perf_counter_ns()
        (sent,) = _STAMP.unpack_from(sample.payload.to_bytes())
        delays.append(now - sent)

    try:
        subscriber = sub.session.declare_subscriber("bench/lat", on_sample)
        publisher = pub.session.declare_publisher(
            "bench/lat",
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        time.sleep(0.5)
        pad = bytes(PAYLOAD - _STAMP.size)
        period_ns = 1_000_000_000 // LATENCY_RATE_HZ
        for warm in (True, False):
            delays.clear()
            n = 200 if warm else N_LATENCY
            t_next = time.perf_counter_ns()
            for _ in range(n):
                wait_ns = t_next - time.perf_counter_ns()
                if (
                    wait_ns > 0
                ):  # sleep, not spin: a spinning thread starves the callback of the GIL
                    time.sleep(wait_ns / 1e9)
                publisher.put(_STAMP.pack(time.perf_counter_ns()) + pad)
                t_next += period_ns
            if not _wait(lambda n=n: len(delays) == n):
                raise RuntimeError(f"lost messages: {len(delays)} of {n}")
        ms = np.asarray(delays, dtype=np.float64) / 1e6
        publisher.undeclare()
        subscriber.undeclare()
        return float(np.percentile(ms, 50)), float(np.percentile(ms, 99)), float(ms.max())
    finally:
        pub.close()
        sub.close()


def viewer_throughput(endpoint: str) -> float:
    """Run frames/s ZenohSink → router → `view()` saving a .rrd, until all were written."""
    frames = list(synthetic.run(N_VIEWER_STEPS, 50))
    stats, ready, stop = ViewerStats(), threading.Event(), threading.Event()
    pub = open_client(endpoint)
    with tempfile.TemporaryDirectory() as tmp:
        thread = threading.Thread(
            target=view,
            args=(endpoint, "cosim/bench-view/**"),
            kwargs={"save": Path(tmp) / "v.rrd", "stop": stop, "ready": ready, "stats": stats},
        )
        thread.start()
        try:
            ready.wait(5)
            time.sleep(0.5)
            t0 = time.perf_counter()
            with ZenohSink(pub.session, "bench-view") as sink:
                for frame in frames:
                    sink.write(frame)
            if not _wait(lambda: stats.total_frames == len(frames)):
                raise RuntimeError(f"viewer got {stats.total_frames} of {len(frames)} frames")
            rate = len(frames) / (time.perf_counter() - t0)
        finally:
            stop.set()
            thread.join(30)
            pub.close()
    return rate


class _TimedSink:
    """A sink wrapper adding up the seconds spent in the wrapped sink's `write`."""

    def __init__(self, sink: ZenohSink) -> None:
        self.sink = sink
        self.seconds = 0.0

    def write(self, frame) -> None:
        t = time.perf_counter()
        self.sink.write(frame)
        self.seconds += time.perf_counter() - t

    def close(self) -> None:
        self.sink.close()


def run_overhead(endpoint: str) -> tuple[float, float, int, float]:
    """Medians: s with ZenohSink, s without, frames received per run, s inside its write."""
    cfg = load_scenario(SCENARIO, [])
    pub, sub = open_client(endpoint), open_client(endpoint)
    counter = _Counter()
    subscriber = sub.session.declare_subscriber("cosim/**", counter)
    in_sink: list[float] = []
    time.sleep(0.5)

    def run(i: int, stream: bool) -> float:
        with tempfile.TemporaryDirectory() as tmp:
            extra = [_TimedSink(ZenohSink(pub.session, f"bench-run-{i}"))] if stream else []
            opts = RunOptions(out=Path(tmp) / "r", plots=False, extra_sinks=extra)
            t = time.perf_counter()
            run_config(cfg, opts)
            elapsed = time.perf_counter() - t
            if stream:
                in_sink.append(extra[0].seconds)
            return elapsed

    try:
        run(-1, True)  # warm up imports, caches and links
        counter.n = 0
        in_sink.clear()
        on, off = [], []
        for i in range(3):  # interleaved, so drift in machine load hits both alike
            on.append(run(i, True))
            off.append(run(i, False))
        _wait(lambda: counter.n % 3 == 0, 5)
        received = counter.n // 3
        subscriber.undeclare()
        return statistics.median(on), statistics.median(off), received, statistics.median(in_sink)
    finally:
        pub.close()
        sub.close()


def _rss_bytes() -> int:
    """Resident set size of this process (Linux /proc)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def slow_subscriber_rss_growth(endpoint: str, n: int = 6000, size: int = 20_000) -> float:
    """MB of resident memory gained after the first quarter of a stream to a slow subscriber
    (router, publisher and subscriber all in this process)."""
    pub, sub = open_client(endpoint), open_client(endpoint)
    got: list[int] = []

    def slow(_sample: zenoh.Sample) -> None:
        got.append(1)
        time.sleep(0.0003)

    try:
        subscriber = sub.session.declare_subscriber("bench/slow", slow)
        publisher = pub.session.declare_publisher(
            "bench/slow", congestion_control=zenoh.CongestionControl.BLOCK
        )
        if not _wait(lambda: publisher.matching_status.matching, 10):
            raise RuntimeError("the subscription did not reach the router")
        filler = bytes(size)
        quarter = 0
        for i in range(n):
            publisher.put(filler)
            if i == n // 4:
                quarter = _rss_bytes()
        end = _rss_bytes()
        if not _wait(lambda: len(got) == n, 120):
            raise RuntimeError(f"lost messages: {len(got)} of {n}")
        publisher.undeclare()
        subscriber.undeclare()
        return (end - quarter) / 1e6
    finally:
        pub.close()
        sub.close()


def main() -> None:
    router = open_router()
    try:
        rss_growth = slow_subscriber_rss_growth(router.endpoint)
        tp = throughput(router.endpoint)
        p50, p99, worst = latency(router.endpoint)
        viewer_rate = viewer_throughput(router.endpoint)
        on, off, received, in_sink = run_overhead(router.endpoint)
    finally:
        router.close()
    print(
        json.dumps(
            {
                "bench": "zenoh",
                "msgs_per_s_1kB": round(tp),
                "target_msgs_per_s_1kB": 20_000,
                "latency_ms_p50_1kB": round(p50, 3),
                "latency_ms_p99_1kB": round(p99, 3),
                "latency_ms_max_1kB": round(worst, 3),
                "latency_rate_hz": LATENCY_RATE_HZ,
                "target_latency_ms_p99": 5,
                "viewer_frames_per_s_to_rrd": round(viewer_rate),
                "run_s_with_zenoh_sink": round(on, 3),
                "run_s_without": round(off, 3),
                "run_frames_streamed": received,
                "run_s_in_zenoh_sink_write": round(in_sink, 3),
                "us_per_frame_in_zenoh_sink_write": round(1e6 * in_sink / max(received, 1), 1),
                "zenoh_sink_overhead": round(on / off, 3),
                "target_zenoh_sink_overhead": 1.1,
                "rss_growth_mb_slow_subscriber_120MB": round(rss_growth, 1),
                "target_rss_growth_mb": 25,
            }
        )
    )


if __name__ == "__main__":
    main()
