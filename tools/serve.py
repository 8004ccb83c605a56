"""`cosim serve`: a Zenoh router plus control queryables that start runs for remote clients.

Remote input is untrusted: requests are admitted by `tools.admission` (YAML text only, size,
no tags or anchors, the kind's schema, the server's caps) before anything runs. The server
picks the run id and the run folder (`<runs_dir>/<run_id>`); nothing in a request names a
file.

Runs execute in worker processes (multiprocessing spawn), each with its own Zenoh client
session and a ZenohSink, so frames stream live under `cosim/<run_id>/...` while the worker
writes its own run folder. A worker that fails, crashes or is killed only changes its run's
state; the queryables answer from this process, which runs no scenario code. At most
`max_runs` run at once, up to `max_queued` wait, and a run over `run_timeout_s` is killed.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import multiprocessing.process
import queue as queue_mod
import secrets
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import zenoh

from bridge import zenoh_ctl, zenoh_wire
from bridge.zenoh_session import OpenedSession, connectable, open_router
from tools.admission import Caps, RequestError, check_request

_CTX = multiprocessing.get_context("spawn")


#: states a run does not leave; the server remembers the newest KEEP_FINISHED of them
FINAL_STATES = ("ok", "failed", "cancelled")
KEEP_FINISHED = 256


@dataclass
class RunRecord:
    run_id: str
    text: str
    run_dir: Path
    state: str = "queued"
    process: multiprocessing.process.BaseProcess | None = None
    pid: int | None = None
    submitted: float = field(default_factory=time.time)
    started: float | None = None
    finished: float | None = None
    exitcode: int | None = None
    error: str | None = None
    progress: dict[str, list[int]] = field(default_factory=dict)

    def status(self) -> dict[str, Any]:
        final = (
            self.run_dir
            if self.run_dir.is_dir()
            else self.run_dir.with_name(self.run_dir.name + ".partial")
        )
        return {
            "run_id": self.run_id,
            "state": self.state,
            "run_dir": str(final),
            "error": self.error,
            "exitcode": self.exitcode,
            "pid": self.pid,
            "progress": self.progress,
            "submitted": self.submitted,
            "started": self.started,
            "finished": self.finished,
        }

    def listed(self, runs_dir: Path) -> dict[str, Any]:
        """The status as `cosim/ctl/runs` lists it for anyone who asks: the run folder
        relative to the server's runs folder and no worker PID (nothing of the server's
        file system or processes)."""
        status = self.status()
        del status["pid"]
        folder = Path(status["run_dir"])
        try:
            status["run_dir"] = folder.relative_to(runs_dir).as_posix()
        except ValueError:
            status["run_dir"] = folder.name
        return status


def _worker(
    text: str,
    run_id: str,
    run_dir: str,
    endpoint: str,
    config_file: str | None,
    rerun: bool,
    plots: bool,
    events: Any,
) -> None:
    """One run in a spawned process; exit code 0 ok, 1 failed, 130 cancelled (SIGTERM)."""

    from sim.core import interrupt

    def on_term(*_: Any) -> None:
        # during the run: stop at the next safe point (recordings closed); before: at once
        interrupt.request()

    signal.signal(signal.SIGTERM, on_term)
    # progress events still queued when the run ends may be dropped: the process must never
    # wait at exit for the parent to read them (a cancelled worker hung there)
    events.cancel_join_thread()
    from bridge.zenoh_cosim import lockstep_for, obs_key
    from bridge.zenoh_session import open_client
    from bridge.zenoh_sink import ZenohSink
    from sim.core.scenario import parse_scenario
    from tools.runner import RunOptions, run_config

    try:
        opened = open_client(endpoint, config_file)
        sink = ZenohSink(opened.session, run_id, owns_session=True)

        def progress(stage: str, done: int, total: int) -> None:
            events.put((run_id, stage, done, total))

        config = parse_scenario(text, f"<{run_id}>")
        controller = lockstep_for(config, opened.session, run_id)
        if controller is not None and not controller.wait_for_agent():
            raise RuntimeError(
                f"lock-step: no agent subscribed to {obs_key(run_id)} within "
                f"{controller.wait_s:g} s"
            )
        options = RunOptions(
            out=Path(run_dir),
            rerun=rerun,
            plots=plots,
            extra_sinks=[sink],
            progress=progress,
            run_id=run_id,
            controller=controller,
        )
        run_config(config, options)
    except KeyboardInterrupt:
        sys.exit(130)
    except BaseException as exc:
        print(f"cosim serve: run {run_id} failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        sys.exit(1)


def describe_scenarios(folder: Path) -> list[dict[str, Any]]:
    from sim.core.scenario import ScenarioError, load_scenario

    rows = []
    for f in sorted(folder.glob("*.yaml")):
        try:
            cfg = load_scenario(f)
            rows.append(
                {"file": f.name, "name": cfg.name, "kind": cfg.kind, "description": cfg.description}
            )
        except ScenarioError as exc:
            rows.append({"file": f.name, "name": None, "kind": None, "error": str(exc.issues[0])})
    return rows


class Server:
    """Control queryables on a router session; `close()` cancels what still runs."""

    def __init__(
        self,
        opened: OpenedSession,
        *,
        runs_dir: Path = Path("runs"),
        scenarios_dir: Path = Path("scenarios"),
        max_runs: int = 2,
        max_queued: int = 16,
        run_timeout_s: float = 600.0,
        caps: Caps | None = None,
        config_file: Path | None = None,
        rerun: bool = True,
        plots: bool = True,
    ) -> None:
        self.opened = opened
        self.session = opened.session
        self.runs_dir = Path(runs_dir)
        self.scenarios_dir = Path(scenarios_dir)
        self.max_runs, self.max_queued = max_runs, max_queued
        self.run_timeout_s = run_timeout_s
        self.caps = caps or Caps()
        self.config_file = str(config_file) if config_file else None
        self.rerun, self.plots = rerun, plots
        self.worker_endpoint = connectable(opened.endpoint)
        self.runs: dict[str, RunRecord] = {}
        self._lock = threading.RLock()
        self._events = _CTX.Queue()
        self._stop = threading.Event()
        self._queryables = [
            self.session.declare_queryable(zenoh_ctl.SCENARIOS, self._guard(self._scenarios)),
            self.session.declare_queryable(zenoh_ctl.RUN, self._guard(self._run)),
            self.session.declare_queryable(f"{zenoh_ctl.STATUS}/*", self._guard(self._status)),
            self.session.declare_queryable(f"{zenoh_ctl.CANCEL}/*", self._guard(self._cancel)),
            self.session.declare_queryable(zenoh_ctl.RUNS, self._guard(self._runs)),
        ]
        self._scheduler = threading.Thread(target=self._schedule, name="cosim-serve", daemon=True)
        self._scheduler.start()

    # -- queryables -------------------------------------------------------------------------

    def _guard(self, handler):
        """Every query gets exactly one reply; nothing a client sends escapes as an exception."""

        def answer(query: zenoh.Query) -> None:
            try:
                body = handler(query)
                query.reply(query.key_expr, json.dumps(body).encode(), encoding=zenoh_ctl.JSON)
            except RequestError as exc:
                query.reply_err(
                    zenoh_ctl.error_payload(exc.message, exc.issues), encoding=zenoh_ctl.JSON
                )
            except Exception as exc:
                error = zenoh_ctl.error_payload(f"server error: {type(exc).__name__}")
                query.reply_err(error, encoding=zenoh_ctl.JSON)
                print(f"cosim serve: {query.key_expr}: {exc!r}", file=sys.stderr)

        return answer

    def _scenarios(self, query: zenoh.Query) -> Any:
        return describe_scenarios(self.scenarios_dir)

    def _run(self, query: zenoh.Query) -> Any:
        payload = query.payload.to_bytes() if query.payload is not None else None
        config = check_request(payload, str(query.parameters), self.caps)
        stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
        run_id = f"{config.name}-{stamp}-s{config.seed}-{secrets.token_hex(3)}"
        zenoh_wire.check_run_id(run_id)
        with self._lock:
            waiting = sum(r.state == "queued" for r in self.runs.values())
            if waiting >= self.max_queued:
                raise RequestError(f"server busy: {waiting} runs already queued")
            self.runs[run_id] = RunRecord(run_id, payload.decode(), self.runs_dir / run_id)
            self._forget_old_runs()
        return {"run_id": run_id, "state": "queued"}

    def _forget_old_runs(self) -> None:
        """Keep the status of the last KEEP_FINISHED finished runs (their folders stay)."""
        done = [r for r in self.runs.values() if r.state in FINAL_STATES]
        for r in sorted(done, key=lambda r: r.finished or 0.0)[:-KEEP_FINISHED]:
            del self.runs[r.run_id]

    def _record(self, query: zenoh.Query) -> RunRecord:
        run_id = str(query.key_expr).rsplit("/", 1)[-1]
        with self._lock:
            record = self.runs.get(run_id)
        if record is None:
            raise RequestError(f"no run {run_id!r} on this server")
        return record

    def _status(self, query: zenoh.Query) -> Any:
        """The run's status; a finished run's also holds its result.json as `result`, so a
        client prints the summary `cosim run` would (`cosim submit --wait`)."""
        with self._lock:
            status = self._record(query).status()
        if status["state"] in FINAL_STATES:
            with contextlib.suppress(OSError, ValueError):
                status["result"] = json.loads((Path(status["run_dir"]) / "result.json").read_text())
        return status

    def _runs(self, query: zenoh.Query) -> Any:
        with self._lock:
            records = sorted(self.runs.values(), key=lambda r: r.submitted)
            return [r.listed(self.runs_dir) for r in records]

    def _cancel(self, query: zenoh.Query) -> Any:
        with self._lock:
            record = self._record(query)
            if record.state == "queued":
                record.state, record.finished = "cancelled", time.time()
            elif record.state == "running" and record.process is not None:
                record.process.terminate()
                record.state = "cancelling"
            return record.status()

    # -- scheduling -------------------------------------------------------------------------

    def _start(self, record: RunRecord) -> None:
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        args = (
            record.text,
            record.run_id,
            str(record.run_dir),
            self.worker_endpoint,
            self.config_file,
            self.rerun,
            self.plots,
            self._events,
        )
        record.process = _CTX.Process(target=_worker, args=args, name=f"cosim-run-{record.run_id}")
        record.process.start()
        record.pid = record.process.pid
        record.state, record.started = "running", time.time()

    def _reap(self, record: RunRecord) -> None:
        assert record.process is not None
        code = record.process.exitcode
        record.exitcode, record.finished = code, time.time()
        if record.state == "cancelling" or code == 130:
            record.state = "cancelled"
        elif code == 0:
            record.state = "ok"
        else:
            record.state = "failed"
            record.error = record.error or self._failure(record, code)
        record.process.close()

    def _failure(self, record: RunRecord, code: int | None) -> str:
        for folder in (record.run_dir, record.run_dir.with_name(record.run_dir.name + ".partial")):
            try:
                result = json.loads((folder / "result.json").read_text())
                if result.get("error"):
                    return str(result["error"])
            except (OSError, ValueError):
                continue
        return f"worker exited with code {code}"

    def _tick(self) -> None:
        while True:
            try:
                run_id, stage, done, total = self._events.get_nowait()
            except queue_mod.Empty:
                break
            with self._lock:
                if run_id in self.runs:
                    self.runs[run_id].progress[stage] = [done, total]
        with self._lock:
            now = time.time()
            for record in self.runs.values():
                proc = record.process
                if record.state in ("running", "cancelling") and proc is not None:
                    if proc.exitcode is not None:
                        self._reap(record)
                    elif record.started and now - record.started > self.run_timeout_s:
                        record.error = f"killed after the {self.run_timeout_s:g} s run time cap"
                        proc.kill()
            running = sum(r.state in ("running", "cancelling") for r in self.runs.values())
            for record in self.runs.values():
                if running >= self.max_runs:
                    break
                if record.state == "queued":
                    self._start(record)
                    running += 1

    def _schedule(self) -> None:
        while not self._stop.wait(0.05):
            try:
                self._tick()
            except Exception as exc:  # the server must stay up; say what went wrong
                print(f"cosim serve: scheduler: {exc!r}", file=sys.stderr)

    def close(self, grace_s: float = 5.0) -> None:
        """Stop answering, cancel running workers (SIGTERM, then SIGKILL), close the router."""
        self._stop.set()
        self._scheduler.join(timeout=5)
        for q in self._queryables:
            with contextlib.suppress(Exception):
                q.undeclare()
        with self._lock:
            procs = [r.process for r in self.runs.values() if r.state in ("running", "cancelling")]
        for proc in procs:
            if proc is not None and proc.exitcode is None:
                proc.terminate()
        deadline = time.monotonic() + grace_s
        for proc in procs:
            if proc is not None:
                proc.join(max(0.0, deadline - time.monotonic()))
                if proc.exitcode is None:
                    proc.kill()
                    proc.join(1)
        self.opened.close()


def serve(
    listen: str,
    *,
    config_file: Path | None = None,
    stop: threading.Event | None = None,
    say: Callable[[str], None] = lambda m: print(m, file=sys.stderr, flush=True),
    **server_options: Any,
) -> None:
    """Run the server until `stop`, SIGTERM or Ctrl-C."""
    stop = stop or threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    opened = open_router(listen, config_file)
    server = Server(opened, config_file=config_file, **server_options)
    say(f"cosim serve: router listening on {opened.endpoint}; control keys cosim/ctl/**")
    try:
        while not stop.wait(0.2):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    say("cosim serve: stopped")
