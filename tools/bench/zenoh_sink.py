"""Benchmark of issue 25: 1 kB frames through cosim's `ZenohSink` against raw zenoh-python.

    python -m tools.bench.zenoh_sink            # prints one JSON line

In one process over loopback TCP (an in-process router, two client sessions), as
`tools.bench.zenoh` measures raw throughput: `N` messages of 1 kB, publisher (BLOCK,
reliable) → router → subscriber counting in its callback, timed until the last one arrived.
Raw: `publisher.put(bytes)` of a 1 kB JSON payload. Sink: `ZenohSink.write(frame)` of
distinct frames whose JSON is 1 kB, each encoded by the sink (`codec.encode`; in a run with
MCAP beside it the encoding is shared): `sink_vs_raw` with a 1 kB text field (the sink's own
path: encoding a string is cheap), `sink_vs_raw_numbers` with 110 floats (Python's JSON
encoder's float formatting then dominates). Raw and sink alternate `REPEAT` times; the ratio
of the median rates. Latency: frames through the sink at 1 kHz, the send time carried as the
frame's `log_time_ns` (the attachment), read in the subscriber callback: p50, p99, max.
"""

from __future__ import annotations

import json
import os
import statistics
import time

import numpy as np
import zenoh

from bridge import codec, zenoh_wire
from bridge.zenoh_session import open_client, open_router
from bridge.zenoh_sink import ZenohSink
from sim.core.frames import Frame
from tools.bench.zenoh import _Counter

N = 20_000
N_LATENCY = 2_000
RATE_HZ = 1_000
REPEAT = 3
RUN = "bench-sink"
TOPIC = "/bench/state"


def _wait(predicate, timeout_s: float = 60.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.001)
    return predicate()


def _frames(n: int, numbers: bool) -> list[Frame]:
    """n distinct frames of about 1 kB of JSON: a text, or a state of numbers."""
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        if numbers:
            data = {"t": i * 1e-3, "values": [round(float(v), 6) for v in rng.random(110)]}
        else:
            data = {"t": i * 1e-3, "text": f"{i:08d}" + "x" * 990}
        out.append(Frame(TOPIC, "cosim.BenchState", i, data))
    return out


def _rate(counter: _Counter, n: int, send) -> float:
    counter.n = 0
    t0 = time.perf_counter_ns()
    send()
    if not _wait(lambda: counter.n == n):
        raise RuntimeError(f"lost messages: {counter.n} of {n}")
    return n / ((counter.last_ns - t0) / 1e9)


def main() -> None:
    frames = _frames(N, numbers=False)
    numbers = _frames(N, numbers=True)
    size = statistics.mean(len(codec.encode(f)) for f in frames[:100])
    size_numbers = statistics.mean(len(codec.encode(f)) for f in numbers[:100])
    payload = codec.encode(frames[0])
    router = open_router()
    pub, sub = open_client(router.endpoint), open_client(router.endpoint)
    try:
        counter = _Counter()
        key = zenoh_wire.key_for(RUN, TOPIC)
        subscriber = sub.session.declare_subscriber(key, counter)
        raw = pub.session.declare_publisher(
            key,
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
        )
        sink = ZenohSink(pub.session, RUN, liveliness=False)
        time.sleep(0.5)

        def send_raw(n: int = N) -> None:
            for _ in range(n):
                raw.put(payload)

        def send_sink(batch: list[Frame] = frames) -> None:
            for frame in batch:
                sink.write(frame)

        _rate(counter, 1000, lambda: send_raw(1000))  # warm up links, queues, publishers
        _rate(counter, 1000, lambda: send_sink(frames[:1000]))
        rates: dict[str, list[float]] = {"raw": [], "sink": [], "sink_numbers": []}
        for _ in range(REPEAT):
            rates["raw"].append(_rate(counter, N, send_raw))
            rates["sink"].append(_rate(counter, N, send_sink))
            rates["sink_numbers"].append(_rate(counter, N, lambda: send_sink(numbers)))
        subscriber.undeclare()

        delays: list[int] = []

        def on_sample(sample: zenoh.Sample) -> None:
            now = time.perf_counter_ns()
            sent, _ = zenoh_wire.parse_attachment(sample.attachment.to_bytes())
            delays.append(now - sent)

        subscriber = sub.session.declare_subscriber(key, on_sample)
        time.sleep(0.5)
        period_ns = 1_000_000_000 // RATE_HZ
        for n in (200, N_LATENCY):  # a warm-up, then the measured stream
            delays.clear()
            t_next = time.perf_counter_ns()
            for i in range(n):
                wait_ns = t_next - time.perf_counter_ns()
                if wait_ns > 0:  # sleep, not spin: a spinning thread starves the callback
                    time.sleep(wait_ns / 1e9)
                data = frames[i].data
                sink.write(Frame(TOPIC, "cosim.BenchState", time.perf_counter_ns(), data))
                t_next += period_ns
            if not _wait(lambda n=n: len(delays) == n):
                raise RuntimeError(f"lost messages: {len(delays)} of {n}")
        ms = np.asarray(delays, dtype=np.float64) / 1e6
        subscriber.undeclare()
        sink.close()
        raw.undeclare()
    finally:
        pub.close()
        sub.close()
        router.close()
    raw_rate, sink_rate, numbers_rate = (
        statistics.median(rates[k]) for k in ("raw", "sink", "sink_numbers")
    )
    print(
        json.dumps(
            {
                "bench": "zenoh_sink_vs_raw",
                "payload_bytes": round(size),
                "raw_msgs_per_s": round(raw_rate),
                "sink_frames_per_s": round(sink_rate),
                "sink_vs_raw": round(sink_rate / raw_rate, 3),
                "target_sink_vs_raw": 0.8,
                "payload_bytes_numbers": round(size_numbers),
                "sink_frames_per_s_numbers": round(numbers_rate),
                "sink_vs_raw_numbers": round(numbers_rate / raw_rate, 3),
                "sink_latency_ms_p50": round(float(np.percentile(ms, 50)), 3),
                "sink_latency_ms_p99": round(float(np.percentile(ms, 99)), 3),
                "sink_latency_ms_max": round(float(ms.max()), 3),
                "target_latency_ms_p99": 1.0,
                "samples_per_s": {k: [round(v) for v in vs] for k, vs in rates.items()},
                "load_avg_1min": round(os.getloadavg()[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()
