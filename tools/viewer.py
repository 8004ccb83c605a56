"""Live viewer: a Zenoh client that draws cosim frame streams in Rerun as they arrive.

    view("tcp/127.0.0.1:7447", save=Path("live.rrd"), duration_s=30)
    view("tcp/127.0.0.1:7447", connect="rerun+http://127.0.0.1:9876/proxy")
    view("tcp/127.0.0.1:7447", spawn=True)

How it works and why:

- One Zenoh client session subscribes to `keyexpr` (default `cosim/**`). The subscriber
  callback runs on a Zenoh thread; it only decodes the sample (`zenoh_wire.frame_from_sample`)
  and puts `(run_id, Frame)` into a bounded queue. When the queue is full the callback waits,
  which pushes back on the router (publishers use `CongestionControl.BLOCK`) instead of
  growing memory: memory is bounded by the queue plus each RerunSink's pending rows.
- The thread that called `view()` drains the queue and writes each frame into one
  `RerunSink` per run id, with `recording_id = run_id`, so runs land in separate recordings
  and a RerunSink is only ever used from one thread (Rerun's time state is per thread).
- Targets: `save` writes .rrd files. With one run the file is `save` itself; when a second
  run appears, the first file is renamed (while open: POSIX keeps writing to it) and every
  run gets `<stem>-<run_id>.rrd` next to `save`. `connect` streams to a running Rerun viewer
  (gRPC URL), `spawn` starts a local viewer (or reuses the one on Rerun's port). Live
  targets are flushed a few times a second, so the view follows the run.
- Stops on the `stop` event, after `duration_s`, on SIGTERM or Ctrl-C (the last two only
  when `view()` runs in the main thread: signal handlers cannot be installed elsewhere). The
  subscription is undeclared first, frames still queued are written, then every sink is
  closed (blueprint sent, file flushed), so each .rrd is complete and readable. A blueprint
  is also sent early, once a run's `/views` and scene are known (`early_blueprint`).
- Samples that are not cosim frames (control replies, lock-step obs/act) are counted in
  `skipped`; frames arriving after the stop began are counted in `dropped`.
"""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rerun as rr
import zenoh

from bridge import zenoh_wire
from bridge.rerun_sink import RerunSink
from bridge.zenoh_session import open_client
from sim.core.frames import Frame

DEFAULT_KEYEXPR = f"{zenoh_wire.PREFIX}/**"
QUEUE_FRAMES = 4096  # frames waiting between the Zenoh callback and the writer
LIVE_FLUSH_S = 0.25  # how often buffered rows are sent to a live viewer
LIVE_MAX_PENDING = 2_000  # rows a live RerunSink buffers before sending
_BATCH = 512  # frames written per wake-up of the writer


@dataclass
class ViewerStats:
    """What one `view()` saw. Fields are updated while it runs (read them from any thread)."""

    frames: dict[str, int] = field(default_factory=dict)  # run id -> frames written
    skipped: int = 0  # samples that were not cosim frames
    dropped: int = 0  # frames that arrived after the stop began
    errors: list[str] = field(default_factory=list)
    paths: dict[str, Path] = field(default_factory=dict)  # run id -> .rrd (with `save`)
    stopped_by: str = ""  # "stop", "duration", "sigterm", "interrupt"
    elapsed_s: float = 0.0

    @property
    def total_frames(self) -> int:
        return sum(self.frames.values())


class _Targets:
    """One RerunSink per run id on the chosen target, or one Foxglove server for all runs."""

    def __init__(
        self,
        save: Path | None,
        connect: str | None,
        spawn: bool,
        stats: ViewerStats,
        foxglove: Any = None,
    ):
        chosen = sum(
            x for x in (save is not None, connect is not None, spawn, foxglove is not None)
        )
        if chosen != 1:
            raise ValueError("choose exactly one viewer target: save, connect, spawn or foxglove")
        self.foxglove = foxglove
        if save is not None and save.suffix != ".rrd":
            raise ValueError(f"--save wants an .rrd path, got {save}")
        self.save = save
        self.connect = connect
        self.spawn = spawn
        self.live = save is None
        self.stats = stats
        self.sinks: dict[str, RerunSink] = {}

    def _per_run(self, run_id: str) -> Path:
        assert self.save is not None
        return self.save.with_name(f"{self.save.stem}-{run_id}.rrd")

    def _file_for(self, run_id: str) -> Path:
        assert self.save is not None
        if not self.sinks:
            return self.save
        if len(self.sinks) == 1:  # a second run: the first one's file gets its run name too
            (first,) = self.sinks
            renamed = self._per_run(first)
            try:
                os.replace(self.save, renamed)
                self.stats.paths[first] = renamed
                self.sinks[first].path = renamed
            except OSError as exc:  # e.g. a platform that cannot rename open files
                self.stats.errors.append(f"{first}: could not rename {self.save}: {exc}")
        return self._per_run(run_id)

    def _target(self) -> Callable[[rr.RecordingStream], None] | None:
        if self.connect is not None:
            url = self.connect
            return lambda rec: rec.connect_grpc(url)
        if self.spawn:
            return lambda rec: rec.spawn(connect=True)
        return None

    def sink(self, run_id: str) -> Any:
        if self.foxglove is not None:  # Foxglove shows one stream: runs follow each other
            self.stats.frames.setdefault(run_id, 0)
            return self.foxglove
        found = self.sinks.get(run_id)
        if found is not None:
            return found
        if self.save is not None:
            path = self._file_for(run_id)
            sink = RerunSink(path, recording_id=run_id, early_blueprint=True)
            self.stats.paths[run_id] = path
        else:
            label = Path(f"{run_id}.live")  # RerunSink's name in messages; nothing is written
            target = self._target()
            sink = RerunSink(
                label,
                recording_id=run_id,
                max_pending=LIVE_MAX_PENDING,
                target=target,
                early_blueprint=True,  # the camera and layout at the start, not at the end
            )
        self.sinks[run_id] = sink
        self.stats.frames.setdefault(run_id, 0)
        return sink

    def flush(self) -> None:
        """Send buffered rows to a live viewer (RerunSink sends them itself at close)."""
        for run_id, sink in self.sinks.items():
            try:
                sink.flush()
            except Exception as exc:
                self.stats.errors.append(f"{run_id}: flush: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        if self.foxglove is not None:
            try:
                self.foxglove.close()
            except Exception as exc:
                self.stats.errors.append(f"foxglove: close: {type(exc).__name__}: {exc}")
        for run_id, sink in self.sinks.items():
            try:
                sink.close()
            except Exception as exc:  # a viewer gone away must not keep the other files open
                self.stats.errors.append(f"{run_id}: close: {type(exc).__name__}: {exc}")


@contextlib.contextmanager
def _signals(flag: threading.Event, reason: list[str]):
    """SIGTERM and SIGINT set `flag` (main thread only), so no write is cut in half."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, _frame) -> None:
        reason.append("sigterm" if signum == signal.SIGTERM else "interrupt")
        flag.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _ask(session: zenoh.Session, key: str, on_reply: Callable[[zenoh.Sample], None]) -> None:
    """Query `key` and hand every answer to `on_reply` (a thread of its own: it waits)."""
    with contextlib.suppress(Exception):
        for reply in session.get(key, timeout=5.0):
            if reply.ok is not None:
                on_reply(reply.ok)


def view(
    endpoint: str,
    keyexpr: str = DEFAULT_KEYEXPR,
    *,
    save: Path | None = None,
    connect: str | None = None,
    spawn: bool = False,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    config_file: str | None = None,
    ready: threading.Event | None = None,
    stats: ViewerStats | None = None,
    say: Callable[[str], None] | None = None,
    foxglove: Any = None,
) -> ViewerStats:
    """Subscribe to `keyexpr` at the router `endpoint` and view every run in Rerun.

    Exactly one target: `save` (.rrd path), `connect` (Rerun gRPC URL), `spawn`, or `foxglove`
    (a `bridge.foxglove_live.FoxgloveLiveSink`: the Foxglove app over WebSocket). Returns
    when `stop` is set, after `duration_s`, or on SIGTERM / Ctrl-C. `ready` is set once the
    subscription is declared; pass `stats` to watch the counts while it runs. `say` is told
    when a run starts and ends (its liveliness token).
    """
    stats = stats if stats is not None else ViewerStats()
    targets = _Targets(Path(save) if save is not None else None, connect, spawn, stats, foxglove)
    started = time.monotonic()
    deadline = None if duration_s is None else started + duration_s
    frames: queue.Queue[tuple[str, Frame | dict[str, str]]] = queue.Queue(maxsize=QUEUE_FRAMES)
    closing = threading.Event()
    counts = threading.Lock()  # skipped/dropped are counted on Zenoh threads
    signalled = threading.Event()
    reason: list[str] = []

    def on_sample(sample: zenoh.Sample) -> None:
        # Runs on a Zenoh thread: never raise out of here.
        try:
            found = zenoh_wire.frame_from_sample(sample)
        except Exception:
            found = None
        if found is None:
            with counts:
                stats.skipped += 1
            return
        while not closing.is_set():
            try:
                frames.put(found, timeout=0.1)
                return
            except queue.Full:
                continue
        with counts:
            stats.dropped += 1

    def on_topics(sample: zenoh.Sample) -> None:
        # a run's topic list (Zenoh thread): queued with the frames, so it is advertised
        # before the run's first frame, which the run publishes after it
        with contextlib.suppress(Exception):
            found = zenoh_wire.topics_from_sample(sample)
            if found is not None and not closing.is_set():
                frames.put(found, timeout=5.0)

    def write(item: tuple[str, Frame | dict[str, str]]) -> None:
        run_id, frame = item
        if isinstance(frame, dict):  # the run's topics: advertised before its frames
            wanted = zenoh.KeyExpr(keyexpr)
            topics = [
                (topic, schema)
                for topic, schema in sorted(frame.items())
                if wanted.intersects(zenoh.KeyExpr(zenoh_wire.key_for(run_id, topic)))
            ]
            try:
                targets.foxglove.advertise(topics)
            except Exception as exc:
                stats.errors.append(f"{run_id} topics: {type(exc).__name__}: {exc}")
            return
        try:
            targets.sink(run_id).write(frame)
            stats.frames[run_id] += 1
        except Exception as exc:  # a frame Rerun refuses: counted, the view goes on
            if len(stats.errors) < 100:
                stats.errors.append(f"{run_id} {frame.topic}: {type(exc).__name__}: {exc}")

    opened = open_client(endpoint, config_file)
    try:
        subscriber = opened.session.declare_subscriber(keyexpr, on_sample)
        topic_lists = []
        if foxglove is not None:  # each run's topics, announced to Foxglove before its frames
            topics_key = f"{zenoh_wire.RUN_FACTS}/*/{zenoh_wire.TOPICS_FACT}"
            topic_lists.append(opened.session.declare_subscriber(topics_key, on_topics))
            # runs already streaming answer for theirs
            threading.Thread(
                target=_ask, args=(opened.session, topics_key, on_topics), daemon=True
            ).start()
        watch = None
        if say is not None:

            def ended(run_id: str) -> None:
                seen = stats.frames.get(run_id)
                say(f"run {run_id} ended" + (f" ({seen} frames viewed)" if seen else ""))

            watch = zenoh_wire.watch_runs(
                opened.session, lambda run_id: say(f"run {run_id} started"), ended
            )
        if ready is not None:
            ready.set()
        last_flush = time.monotonic()
        with _signals(signalled, reason):
            while True:
                if signalled.is_set():
                    stats.stopped_by = reason[0] if reason else "interrupt"
                    break
                if stop is not None and stop.is_set():
                    stats.stopped_by = "stop"
                    break
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    stats.stopped_by = "duration"
                    break
                try:
                    item = frames.get(timeout=0.05)
                except queue.Empty:
                    item = None
                if item is not None:
                    write(item)
                    for _ in range(_BATCH - 1):
                        try:
                            write(frames.get_nowait())
                        except queue.Empty:
                            break
                if targets.live and time.monotonic() - last_flush >= LIVE_FLUSH_S:
                    targets.flush()
                    last_flush = time.monotonic()
            closing.set()
            for declared in (subscriber, *topic_lists):
                with contextlib.suppress(Exception):
                    declared.undeclare()
            if watch is not None:
                with contextlib.suppress(Exception):
                    watch.undeclare()
            while True:  # frames that arrived before the stop are written, not lost
                try:
                    write(frames.get_nowait())
                except queue.Empty:
                    break
    finally:
        closing.set()
        targets.close()
        opened.close()
        stats.elapsed_s = time.monotonic() - started
    return stats
