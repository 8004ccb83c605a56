"""`cosim`: the command line (typer + rich). Exit codes: 0 ok, 2 bad input, 1 other, 130 Ctrl-C."""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from typer.core import TyperOption

from sim.core.kind import Cell
from sim.core.kind import Table as KindTable
from sim.core.scenario import ScenarioError, load_scenario


def _flag_type(self, ctx) -> str | None:
    """An on/off flag takes no value, so its help row shows no type (typer's rich help
    prints `<bool>` beside every flag, --help included)."""
    return None if self.is_flag else _option_type(self, ctx)


_option_type = TyperOption.display_type_rich
TyperOption.display_type_rich = _flag_type  # type: ignore[method-assign]

app = typer.Typer(
    name="cosim",
    help="Co-simulation testbed for optimisation in robot motion planning.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
out = Console()
err = Console(stderr=True)

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

# options the Zenoh commands share
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
ZenohConfigOption = Annotated[
    Path | None, typer.Option(help="Zenoh JSON5 config (TLS, user/password)")
]
KeyExprArgument = Annotated[str, typer.Argument(help="key expression, e.g. cosim/<run_id>/**")]
ConnectOption = Annotated[str, typer.Option(help="router endpoint")]


def _fail(message: str, code: int = 1) -> typer.Exit:
    err.print(f"[red]error:[/red] {message}", highlight=False, markup=True, soft_wrap=True)
    return typer.Exit(code)


def _scenario_error(exc: ScenarioError) -> typer.Exit:
    for issue in exc.issues:
        err.print(str(issue), highlight=False, markup=False, soft_wrap=True)
    return typer.Exit(EXIT_BAD_INPUT)


@app.command("list")
def list_scenarios(
    folder: Annotated[Path, typer.Argument(help="folder of scenario files")] = Path("scenarios"),
) -> None:
    """Scenarios in a folder, with kind and one-line description."""
    if not folder.exists():
        raise _fail(f"folder {folder} does not exist", EXIT_BAD_INPUT)
    if not folder.is_dir():
        raise _fail(f"{folder} is not a folder", EXIT_BAD_INPUT)
    files = sorted(folder.glob("*.yaml"))
    if not files:
        raise _fail(f"no scenario files in {folder}", EXIT_BAD_INPUT)
    table = Table("file", "kind", "description", title=f"scenarios in {folder}")
    table.columns[0].no_wrap = True
    for f in files:
        try:
            cfg = load_scenario(f)
            name = f.name if cfg.name == f.stem else f"{f.name} ({cfg.name})"
            table.add_row(name, cfg.kind, cfg.description)
        except ScenarioError as exc:
            table.add_row(f.name, "[red]invalid[/red]", str(exc.issues[0]))
    out.print(table)


@app.command()
def validate(files: Annotated[list[Path], typer.Argument(help="scenario files")]) -> None:
    """Check scenarios against their schema; errors as FILE:LINE:COL: field: message."""
    bad = False
    for f in files:
        try:
            cfg = load_scenario(f)
            out.print(f"{f}: ok ({cfg.kind})", highlight=False, markup=False, soft_wrap=True)
        except ScenarioError as exc:
            bad = True
            for issue in exc.issues:
                err.print(str(issue), highlight=False, markup=False, soft_wrap=True)
    if bad:
        raise typer.Exit(EXIT_BAD_INPUT)


@app.command("kinds")
def list_kinds() -> None:
    """Scenario kinds: the built-in ones and those installed packages add (cosim.kinds)."""
    from sim.core import registry

    table = Table("kind", "from", "config", title="scenario kinds")
    for name in registry.names():
        where = "built in" if name in registry.BUILTIN else "plug-in"
        try:
            table.add_row(name, where, registry.spec(name).config)
        except Exception as exc:  # a broken plug-in is listed, with why
            table.add_row(name, where, f"[red]{escape(f'{type(exc).__name__}: {exc}')}[/red]")
    out.print(table)


@app.command()
def check(
    kind: Annotated[str, typer.Argument(help="a kind name (see `cosim kinds`)")],
    scenario: Annotated[
        Path | None, typer.Option(help="scenario to run (default: the kind's example)")
    ] = None,
    run: Annotated[bool, typer.Option("--run/--no-run", help="also run it, twice")] = True,
    show_traceback: Annotated[
        bool, typer.Option("--traceback", help="the whole trace of an exception in the kind")
    ] = False,
    strict: Annotated[bool, typer.Option(help="warnings fail the check too")] = False,
) -> None:
    """Check a kind against the contract: what a kind author gets wrong, and where."""
    from tools.kind_check import check_kind

    if scenario is not None and not scenario.is_file():
        raise _fail(f"--scenario {scenario}: no such file", EXIT_BAD_INPUT)
    report = check_kind(kind, scenario, run=run)
    for line in report.passed:
        out.print(f"ok: {line}", highlight=False, markup=False, soft_wrap=True)
    for line in report.warnings:
        err.print(f"[yellow]warning[/yellow]: {escape(line)}", highlight=False, soft_wrap=True)
    for line in report.problems:
        err.print(f"[red]FAIL[/red]: {escape(line)}", highlight=False, soft_wrap=True)
    if show_traceback:
        for trace in report.traces:
            err.print(trace, highlight=False, markup=False, soft_wrap=True, end="")
    if not report.ok or (strict and report.warnings):
        raise typer.Exit(1)
    warned = f" ({len(report.warnings)} warning{'s' * (len(report.warnings) > 1)})"
    out.print(
        f"kind {kind!r} keeps the contract{warned if report.warnings else ''}", highlight=False
    )


class _StageLines:
    """Progress where stderr is not a terminal (a log, a pipe): a line when a stage starts,
    when it ends and, for long stages, at most every few seconds in between with an estimate
    of what is left, so a log shows where a run is without the bars' redraws."""

    EVERY_S = 5.0

    def __init__(self) -> None:
        self._started: dict[str, float] = {}
        self._last: dict[str, float] = {}
        self._finished: set[str] = set()

    def __enter__(self) -> _StageLines:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def __call__(self, stage: str, done: int, total: int) -> None:
        now = time.monotonic()
        if done == 0 and stage in self._finished:  # the stage again (IPOPT for the next
            self._finished.discard(stage)  # solution): timed afresh
            self._started.pop(stage, None)
        first = stage not in self._started
        started = self._started.setdefault(stage, now)
        finished = done >= total
        if finished and stage in self._finished:  # said already (IPOPT's last iteration,
            return  # then where it stopped)
        if not (first or finished or now - self._last.get(stage, now) >= self.EVERY_S):
            return
        self._last[stage] = now
        elapsed = now - started
        text = f"{stage} {done}/{total}"
        if finished:
            self._finished.add(stage)
            text += f" done in {elapsed:.1f} s"
        elif done:
            text += f" ({elapsed:.0f} s, about {elapsed * (total - done) / done:.0f} s left)"
        err.print(text, highlight=False, markup=False)


class _StageBars:
    """Rich progress bars, one per stage, with elapsed time and an estimate of what is left."""

    def __init__(self) -> None:
        self.bar = Progress(
            TextColumn("{task.description:<8}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=err,
            transient=False,
        )
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> _StageBars:
        self.bar.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.bar.__exit__(*exc)

    def __call__(self, stage: str, done: int, total: int) -> None:
        new = stage not in self._tasks
        if new:
            self._tasks[stage] = self.bar.add_task(stage, total=total)
        elif done == 0 and self.bar.tasks[self._tasks[stage]].finished:
            self.bar.reset(self._tasks[stage], total=total)  # the stage again: timed afresh
        self.bar.update(self._tasks[stage], completed=done, total=total)
        if new:
            self.bar.refresh()  # a stage shows when it starts, not at the next redraw


def _progress_display() -> _StageBars | _StageLines:
    return _StageBars() if err.is_terminal else _StageLines()


def _render(table: KindTable) -> Table:
    """A kind's summary table (`sim.core.kind.Table`) as a rich table; alarms in red."""

    def cell(c: str | Cell) -> str:
        if isinstance(c, Cell):
            return f"[red]{escape(c.text)}[/red]" if c.alarm else escape(c.text)
        return escape(c)

    if table.columns is None:
        out_table = Table(title=escape(table.title), show_header=False)
    else:
        out_table = Table(title=escape(table.title))
        for col in table.columns:
            out_table.add_column(escape(col.name), justify="right" if col.numeric else "left")
    for row in table.rows:
        out_table.add_row(*(cell(c) for c in row))
    if table.caption:
        out_table.caption = escape(table.caption)
    return out_table


def _summary(outcome) -> None:
    """The kind's tables, the timing line, the run folder and the verdict."""
    _print_summary(outcome.kind, outcome.result, f"run folder: {outcome.run_dir}")


def _print_summary(kind, result: dict, where: str) -> None:
    for table in kind.summary(result):
        out.print(_render(table))
    t = result.get("timing", {})
    warm = any(s.get("stage") == "warm" for s in result.get("solutions", []))
    out.print(
        f"{'warm start' if warm else 'GA'} {t.get('ga_s', 0):.2f} s "
        f"({int(t.get('ga_evals', 0))} evaluations), refine "
        f"{t.get('refine_s', 0):.2f} s, {kind.simulate_label} {t.get('verify_s', 0):.2f} s",
        highlight=False,
    )
    out.print(where, highlight=False)
    _print_verdict(result)


def _print_verdict(result: dict) -> None:
    """The verdict last, in colour: green passed, red failed, yellow when nothing was checked."""
    from sim.core.verdict import verdict_lines

    verdict = result.get("verdict")
    if verdict is None:
        return
    style = {True: "bold green", False: "bold red", None: "bold yellow"}[verdict["passed"]]
    for line in verdict_lines(verdict):
        out.print(line, style=style, highlight=False, markup=False, soft_wrap=True)


@app.command()
def run(
    file: Annotated[Path, typer.Argument(help="scenario file")],
    seed: Annotated[int | None, typer.Option(help="override the scenario seed")] = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="run folder")] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override a field: a.b=value")
    ] = None,
    mcap: Annotated[bool, typer.Option("--mcap/--no-mcap", help="write recording.mcap")] = True,
    rerun: Annotated[bool, typer.Option("--rerun/--no-rerun", help="write recording.rrd")] = True,
    runs_dir: Annotated[Path, typer.Option(help="parent folder of run folders")] = Path("runs"),
    zenoh: Annotated[
        str | None,
        typer.Option(
            help="also stream every frame to cosim/<run_id>/<topic> over Zenoh: a router "
            "endpoint (tcp/127.0.0.1:7447), or 'embedded[:PORT]' for an in-process loopback "
            "router (on a free port, or on PORT)"
        ),
    ] = None,
    foxglove: Annotated[
        bool,
        typer.Option(
            "--foxglove",
            help="serve every frame live to the Foxglove app (WebSocket on --foxglove-port)",
        ),
    ] = False,
    foxglove_port: Annotated[
        int, typer.Option(help="--foxglove: WebSocket port (loopback)", min=0, max=65535)
    ] = 8765,
    wait_subscribers: Annotated[
        float | None,
        typer.Option(
            help="with --zenoh or --foxglove: wait up to this many seconds for a subscriber "
            "(cosim record or view, the Foxglove app) before starting",
            min=0,
            max=3600,
        ),
    ] = None,
    zenoh_config: ZenohConfigOption = None,
    strict: Annotated[
        bool,
        typer.Option(
            "--strict",
            help="exit 1 when the verdict fails (physics did not confirm a simulated solution)",
        ),
    ] = False,
) -> None:
    """Optimise, refine, simulate the chosen solution(s) and record them."""
    from tools.runner import RunOptions, load_config, run_id_for

    options = RunOptions(
        seed=seed,
        out=out_dir,
        overrides=list(set_ or []),
        mcap=mcap,
        rerun=rerun,
        runs_dir=runs_dir,
    )
    try:
        config = load_config(file, options)
    except ScenarioError as exc:
        raise _scenario_error(exc) from None
    if out_dir is not None and out_dir.exists():
        raise _fail(f"--out {out_dir} already exists", EXIT_BAD_INPUT)
    options.run_id = run_id_for(config.name, config.seed)
    lockstep = config.lockstep()
    if lockstep is not None and not zenoh:
        raise _fail(f"{file}: {lockstep.source} (lock-step): give --zenoh ENDPOINT", EXIT_BAD_INPUT)
    if wait_subscribers is not None and not (zenoh or foxglove):
        raise _fail("--wait-subscribers: give --zenoh ENDPOINT or --foxglove too", EXIT_BAD_INPUT)
    live = None
    opened = _open_zenoh(zenoh, zenoh_config, options) if zenoh else None
    try:
        if foxglove:
            live = _foxglove_server(foxglove_port, _run_topics(config, options))
            options.extra_sinks.append(live)
            if wait_subscribers is not None and not zenoh:
                _wait_for_foxglove(live, wait_subscribers)
        if opened is not None:
            if wait_subscribers is not None:
                _wait_for_subscriber(opened.session, options.run_id, wait_subscribers)
            _attach_lockstep(config, opened.session, options)
        outcome = _run_with_progress(config, options)
    finally:
        if options.controller is not None:
            options.controller.close()
        if opened is not None:
            opened.close()
        if live is not None:
            live.close()
    _summary(outcome)
    if strict and outcome.result.get("verdict", {}).get("passed") is False:
        raise typer.Exit(1)


@contextmanager
def _zenoh_input():
    """A router that is not there or a bad Zenoh config file: exit 2 with Zenoh's reason."""
    from bridge.zenoh_session import ZenohSessionError

    try:
        yield
    except ZenohSessionError as exc:
        raise _fail(str(exc), EXIT_BAD_INPUT) from None


def _open_zenoh(endpoint: str, config_file: Path | None, options):
    """The Zenoh session of `run --zenoh`, its sink factory, and the lock-step controller
    when the scenario asks for one."""
    from bridge.zenoh_session import open_session
    from bridge.zenoh_sink import ZenohSink

    with _zenoh_input():
        opened = open_session(endpoint, config_file)
    if opened.embedded:
        err.print(f"zenoh: embedded router listening on {opened.endpoint}", highlight=False)
    err.print(f"zenoh: streaming to cosim/{options.run_id}/**", highlight=False)
    options.sink_factories.append(lambda run_id: ZenohSink(opened.session, run_id))
    return opened


def _wait_for_subscriber(session, run_id: str, timeout_s: float) -> None:
    """Wait until something subscribes to the run's frames (a publisher of its first topic
    sees a matching subscriber), or `timeout_s` passes; say which."""
    from bridge import zenoh_wire

    key = zenoh_wire.key_for(run_id, "/views")
    err.print(
        f"zenoh: waiting up to {timeout_s:g} s for a subscriber to cosim/{run_id}/**",
        highlight=False,
    )
    probe = session.declare_publisher(key)
    try:
        deadline = time.monotonic() + timeout_s
        while not probe.matching_status.matching:
            if time.monotonic() >= deadline:
                err.print("zenoh: no subscriber yet; starting anyway", highlight=False)
                return
            time.sleep(0.05)
        err.print("zenoh: a subscriber is listening; starting", highlight=False)
    finally:
        probe.undeclare()


def _run_topics(config, options) -> tuple[tuple[str, str], ...]:
    """Every topic of the run, for `--foxglove` to announce before it starts (a topic first
    advertised mid-run can be lost to a watching client); the kind made for it is the run's."""
    from sim.core import registry
    from tools.runner import run_topics

    try:
        options.kind = registry.kind_class(config.kind)(config)
    except Exception as exc:  # as a failing run says it
        if os.environ.get("COSIM_DEBUG"):
            raise
        raise _fail(f"run failed: {type(exc).__name__}: {exc}") from None
    return tuple(run_topics(config, options.kind).items())


def _wait_for_foxglove(live, timeout_s: float) -> None:
    err.print(
        f"foxglove: waiting up to {timeout_s:g} s for the Foxglove app to subscribe on {live.url}",
        highlight=False,
        markup=False,
    )
    if live.wait_for_subscriber(timeout_s):
        err.print("foxglove: a client subscribed; starting", highlight=False, markup=False)
    else:
        err.print("foxglove: no subscriber yet; starting anyway", highlight=False, markup=False)


def _attach_lockstep(config, session, options) -> None:
    """Lock-step co-simulation: wait for the external agent, then let it drive the robots."""
    from bridge.zenoh_cosim import lockstep_for, obs_key

    ctl = lockstep_for(config, session, options.run_id)
    if ctl is None:
        return
    options.controller = ctl
    err.print(
        f"lock-step: waiting up to {ctl.wait_s:g} s for agent {ctl.agent!r} on "
        f"{obs_key(options.run_id)}",
        highlight=False,
    )
    if not ctl.wait_for_agent():
        raise _fail(
            f"lock-step: no agent subscribed to {obs_key(options.run_id)} within "
            f"{ctl.wait_s:g} s (start e.g. `python -m tools.agent SCENARIO --connect "
            "ENDPOINT` first)"
        )


def _run_with_progress(config, options):
    from sim.core import interrupt
    from tools.runner import run_config

    display = _progress_display()
    options.progress = display
    quiet = interrupt.on_request(
        lambda: err.print(
            "stopping at the next safe point and closing the recordings… (Ctrl-C again to abort)",
            highlight=False,
            markup=False,
        )
    )
    try:
        with display:
            return run_config(config, options)
    except KeyboardInterrupt:
        err.print("interrupted: recordings closed, run folder left as .partial")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except Exception as exc:  # a run that fails says why, without a traceback
        if os.environ.get("COSIM_DEBUG"):
            raise
        raise _fail(f"run failed: {type(exc).__name__}: {exc}") from None
    finally:
        quiet()


@app.command()
def sweep(
    file: Annotated[Path, typer.Argument(help="scenario file")],
    grid: Annotated[
        list[str] | None, typer.Option(help="a.b=v1,v2,...: every combination of the values")
    ] = None,
    random: Annotated[
        int | None, typer.Option(help="N points drawn in the --range box", min=1)
    ] = None,
    range_: Annotated[
        list[str] | None, typer.Option("--range", help="a.b=lo:hi, with --random N")
    ] = None,
    seed: Annotated[int, typer.Option(help="seed of the --random draw")] = 0,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override a field at every point: a.b=value")
    ] = None,
    workers: Annotated[int, typer.Option(help="local worker processes", min=1, max=256)] = 1,
    dask: Annotated[
        str | None, typer.Option(help="run on a Dask cluster: scheduler address, tcp://HOST:PORT")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="sweep folder (default: runs/<name>-sweep-<hash>)")
    ] = None,
    runs_dir: Annotated[Path, typer.Option(help="parent folder of sweep folders")] = Path("runs"),
    mcap: Annotated[
        bool, typer.Option("--mcap/--no-mcap", help="each point's recording.mcap")
    ] = True,
    rerun: Annotated[bool, typer.Option("--rerun/--no-rerun", help="each point's .rrd")] = False,
    plots: Annotated[bool, typer.Option("--plots/--no-plots", help="each point's pictures")] = True,
    zenoh: Annotated[
        str | None,
        typer.Option(help="publish each finished point on cosim/<sweep_id>/sweep/point"),
    ] = None,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Run the scenario at every point of a grid or a random draw: a run folder per point and
    one table (sweep.parquet, sweep.csv); started again, it skips the points already done."""
    from tools import sweep as sw

    try:
        if (grid is None) == (random is None):
            raise sw.SweepError("give --grid a.b=v1,v2 (repeatable) or --random N with --range")
        if random is not None:
            if not range_:
                raise sw.SweepError("--random N needs --range a.b=lo:hi")
            points = sw.random_points(random, [sw.parse_range(r) for r in range_], seed)
        else:
            if range_:
                raise sw.SweepError("--range goes with --random N, not --grid")
            points = sw.grid_points([sw.parse_grid(g) for g in grid or []])
        plan = sw.plan_sweep(
            file,
            points,
            overrides=list(set_ or []),
            out=out_dir,
            runs_dir=runs_dir,
            mcap=mcap,
            rerun=rerun,
            plots=plots,
            option="--grid" if random is None else "--range",
        )
    except ScenarioError as exc:
        raise _scenario_error(exc) from None
    except sw.SweepError as exc:
        raise _fail(str(exc), EXIT_BAD_INPUT) from None
    where = f"Dask at {dask}" if dask else f"{workers} local worker(s)"
    err.print(
        f"sweep {plan.sweep_id}: {len(plan.jobs)} points, {len(plan.done)} done already, "
        f"on {where}; folder {plan.sweep_dir}",
        highlight=False,
    )
    publish, opened, sink = None, None, None
    if zenoh:
        from bridge.zenoh_session import open_session
        from bridge.zenoh_sink import ZenohSink
        from sim.core.frames import Frame

        with _zenoh_input():
            opened = open_session(zenoh, zenoh_config)
        sink = ZenohSink(opened.session, plan.sweep_id)
        err.print(f"zenoh: points on cosim/{plan.sweep_id}/sweep/point", highlight=False)

        def publish(row) -> None:
            sink.write(Frame(sw.ZENOH_TOPIC, "cosim.SweepPoint", int(row["point"]), row))

    if plan.done:
        err.print(_skipped_text(plan), highlight=False, markup=False)
    bar = _progress_display()
    failed = [0]
    todo = len(plan.todo)
    ran = [0]

    def on_row(row, done, total) -> None:
        if row.get("skipped"):  # done before: named above, not counted as run now
            return
        if row.get("status") != "ok":
            failed[0] += 1
            err.print(
                f"point {row['point']} ({row['folder']}): {row['status']}: {row['error']}",
                highlight=False,
                markup=False,
            )
        ran[0] += 1
        bar("sweep", ran[0], todo)

    try:
        with bar:
            if todo:  # the clock starts with the first point, not when it ends
                bar("sweep", 0, todo)
            rows = sw.run_sweep(plan, workers=workers, dask=dask, on_row=on_row, publish=publish)
    except KeyboardInterrupt:
        err.print("interrupted: the table holds the points done; run again to resume")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except OSError as exc:  # a Dask scheduler that is not there
        raise _fail(f"sweep: {exc}") from None
    finally:
        if sink is not None:
            sink.close()
        if opened is not None:
            opened.close()
    ok = sum(r.get("status") == "ok" for r in rows)
    out.print(
        f"{ok} of {len(rows)} points ok; table {plan.sweep_dir / 'sweep.parquet'} (and .csv), "
        f"picture {plan.sweep_dir / 'sweep.png'}",
        highlight=False,
    )


def _skipped_text(plan) -> str:
    """What a resumed sweep skips: the points whose run completed before, by folder."""
    folders = [Path(plan.jobs[i].run_dir).name for i in sorted(plan.done)]
    shown = ", ".join(folders[:8]) + (f", … ({len(folders) - 8} more)" if len(folders) > 8 else "")
    left = len(plan.jobs) - len(folders)
    then = f"running the other {left}" if left else "nothing left to run"
    return f"skipping {len(folders)} point(s) done before ({shown}): their rows are kept; {then}"


def _mcap_of(path: Path) -> Path:
    """The MCAP file of a run folder or the file itself; exit 2 if there is none, or if the
    file is something else (a result.json, a scenario)."""
    from bridge.mcap_read import NotMcapError, check_mcap

    if path.is_dir():
        path = path / "recording.mcap"
    if not path.is_file():
        raise _fail(f"no MCAP recording at {path}", EXIT_BAD_INPUT)
    try:
        with open(path, "rb") as f:
            check_mcap(f, path)
    except NotMcapError as exc:
        raise _fail(str(exc), EXIT_BAD_INPUT) from None
    except OSError as exc:
        raise _fail(f"{path}: {exc.strerror or exc}", EXIT_BAD_INPUT) from None
    return path


def _metadata_of(path: Path) -> dict[str, str]:
    from bridge.mcap_read import read_metadata

    try:
        return read_metadata(path)
    except KeyError:
        return {}


def _run_id_of(path: Path) -> str:
    return _metadata_of(path).get("run_id") or path.stem


def _recoverable(path: Path) -> bool:
    """True for a complete MCAP. For a truncated one (a run killed before it closed its
    recording): a warning saying what it still holds, or exit 2 when that is nothing."""
    from bridge.mcap_read import inspect as inspect_mcap
    from bridge.mcap_read import is_complete

    if is_complete(path):
        return True
    summary = inspect_mcap(path)
    if summary.recovered_messages == 0:
        raise _fail(
            f"{path} is truncated (the writer did not finish) and holds no complete frame: "
            "nothing to replay",
            EXIT_BAD_INPUT,
        )
    spans = []
    if "sim_time" in summary.time_range:
        spans.append(f"sim time up to {summary.time_range['sim_time'][1] / 1e9:.2f} s")
    if "generation" in summary.time_range:
        spans.append(f"generations up to {summary.time_range['generation'][1]}")
    err.print(
        f"warning: {path} is truncated (the writer did not finish): replaying the "
        f"{summary.recovered_messages} frames it holds"
        + (f" ({', '.join(spans)})" if spans else ""),
        highlight=False,
        markup=False,
        soft_wrap=True,
    )
    return False


@app.command()
def inspect(file: Annotated[Path, typer.Argument(help="an MCAP file or a run folder")]) -> None:
    """Topics, message counts, time range and metadata of a recording (truncated ones too)."""
    from bridge.mcap_read import inspect as inspect_mcap

    path = _mcap_of(file)
    try:
        summary = inspect_mcap(path)
    except Exception as exc:
        raise _fail(f"{path}: not a readable MCAP file ({exc})", EXIT_BAD_INPUT) from None
    typer.echo(summary.render())


@app.command()
def replay(
    source: Annotated[Path, typer.Argument(help="a run folder or an MCAP file")],
    to: Annotated[str, typer.Option(help="rerun (an .rrd file) or zenoh (live)")] = "rerun",
    out_file: Annotated[Path | None, typer.Option("--out", help="where to write (.rrd)")] = None,
    verify: Annotated[
        bool, typer.Option("--verify", help="re-run from the recorded scenario and compare")
    ] = False,
    connect: Annotated[
        str, typer.Option(help="--to zenoh: router endpoint, or 'embedded'")
    ] = "tcp/127.0.0.1:7447",
    speed: Annotated[
        float, typer.Option(help="--to zenoh: playback speed (2 = twice as fast)", min=1e-3)
    ] = 1.0,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Replay a recording into Rerun or onto Zenoh, or re-simulate it and check it is identical.

    A truncated recording (a run killed before it closed it) is replayed as far as it goes,
    with a warning; --verify needs a completed run."""
    path = _mcap_of(source)
    if verify:
        own_run = path.name == "recording.mcap" and (path.parent / "result.json").is_file()
        run_dir = source if source.is_dir() else (path.parent if own_run else None)
        raise typer.Exit(_verify(path, run_dir))
    if to not in ("rerun", "zenoh"):
        raise _fail(f"--to {to}: use 'rerun' or 'zenoh'", EXIT_BAD_INPUT)
    complete = _recoverable(path)
    if to == "zenoh":
        raise typer.Exit(_replay_to_zenoh(path, connect, zenoh_config, speed, complete))
    from bridge.replay import replay_to_rerun

    target = out_file or path.with_name(path.stem + ".replay.rrd")
    if not target.parent.is_dir():
        raise _fail(f"--out {target}: folder {target.parent} does not exist", EXIT_BAD_INPUT)
    if target.is_dir():
        raise _fail(f"--out {target} is a folder: give a file name (.rrd)", EXIT_BAD_INPUT)
    n = replay_to_rerun(path, target, recording_id=_run_id_of(path), allow_truncated=not complete)
    out.print(f"replayed {n} frames from {path} into {target}", highlight=False)


def _replay_to_zenoh(
    path: Path, endpoint: str, config_file: Path | None, speed: float, complete: bool
) -> int:
    from bridge.mcap_read import inspect as inspect_mcap
    from bridge.mcap_read import read_attachments
    from bridge.zenoh_replay import replay as replay_frames
    from bridge.zenoh_session import open_session
    from bridge.zenoh_sink import ZenohSink

    run_id = _run_id_of(path)
    with _zenoh_input():
        opened = open_session(endpoint, config_file)
    try:
        err.print(
            f"replaying {path} to cosim/{run_id}/** via {opened.endpoint} at {speed:g}x",
            highlight=False,
        )
        with ZenohSink(opened.session, run_id) as sink:
            sink.announce(_metadata_of(path), read_attachments(path))  # recorders keep them
            sink.announce_topics({t.topic: t.schema for t in inspect_mcap(path).topics})
            n = replay_frames(path, sink, speed=speed, allow_truncated=not complete)
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    finally:
        opened.close()
    out.print(f"replayed {n} frames of {run_id}", highlight=False)
    return 0


@app.command()
def serve(
    listen: Annotated[str, typer.Option(help="router endpoint to listen on")] = (
        "tcp/127.0.0.1:7447"
    ),
    max_runs: Annotated[int, typer.Option(help="runs at once", min=1, max=64)] = 2,
    max_queued: Annotated[int, typer.Option(help="runs waiting", min=0, max=1000)] = 16,
    run_timeout: Annotated[float, typer.Option(help="s before a run is killed", min=1)] = 600.0,
    zenoh_config: ZenohConfigOption = None,
    runs_dir: Annotated[Path, typer.Option(help="parent folder of run folders")] = Path("runs"),
    scenarios_dir: Annotated[Path, typer.Option(help="listed on cosim/ctl/scenarios")] = Path(
        "scenarios"
    ),
) -> None:
    """A Zenoh router with control queryables cosim/ctl/** that start and watch runs."""
    from tools.serve import serve as run_server

    with _zenoh_input():
        run_server(
            listen,
            config_file=zenoh_config,
            max_runs=max_runs,
            max_queued=max_queued,
            run_timeout_s=run_timeout,
            runs_dir=runs_dir,
            scenarios_dir=scenarios_dir,
        )


@contextmanager
def _control():
    """The server's error replies: exit 2 with its message and issues; no server: exit 1."""
    from bridge.zenoh_ctl import ControlError

    try:
        yield
    except ControlError as exc:
        for issue in exc.issues:
            err.print(issue, highlight=False, markup=False, soft_wrap=True)
        code = 1 if exc.message.startswith("no cosim server answered") else EXIT_BAD_INPUT
        raise _fail(escape(exc.message), code) from None


@contextmanager
def _client(connect: str, config_file: Path | None):
    from bridge.zenoh_session import open_client

    with _zenoh_input():
        opened = open_client(connect, config_file)
    try:
        yield opened.session
    finally:
        opened.close()


def _progress_text(progress: dict[str, list[int]]) -> str:
    return ", ".join(f"{stage} {done}/{total}" for stage, (done, total) in progress.items())


def _follow(session, run_id: str, poll_s: float = 0.5, config=None) -> int:
    """Print a served run's progress until it ends; its exit code (0 ok, 1 failed, 130
    cancelled). Ctrl-C stops following, not the run. With the run's `config`, a run that
    ended with a result.json gets the summary and verdict `cosim run` prints."""
    from bridge.zenoh_ctl import FINAL_STATES, run_status

    shown: dict[str, list[int]] = {}
    state = ""
    try:
        while True:
            with _control():
                status = run_status(session, run_id)
            if status["state"] != state:
                state = status["state"]
                err.print(f"{run_id}: {state}", highlight=False, markup=False)
            for stage, (done, total) in status.get("progress", {}).items():
                if shown.get(stage) != [done, total] and (done in (0, total) or stage not in shown):
                    err.print(f"{stage} {done}/{total}", highlight=False, markup=False)
                shown[stage] = [done, total]
            if state in FINAL_STATES:
                break
            time.sleep(poll_s)
    except KeyboardInterrupt:
        err.print(f"stopped following; the run goes on (cosim cancel {run_id} stops it)")
        return EXIT_INTERRUPTED
    if state == "ok":
        where = f"run {run_id} ok: run folder {status['run_dir']} on the server"
        if config is not None and status.get("result"):  # the summary, the verdict last
            from sim.core import registry

            _print_summary(registry.kind_class(config.kind)(config), status["result"], where)
        else:
            out.print(where, highlight=False)
        return 0
    if state == "cancelled":
        err.print(f"run {run_id} cancelled", highlight=False, markup=False)
        return EXIT_INTERRUPTED
    err.print(f"error: run {run_id} failed: {status.get('error')}", highlight=False, markup=False)
    return 1


@app.command()
def submit(
    file: Annotated[Path, typer.Argument(help="scenario file")],
    connect: ConnectOption = DEFAULT_ENDPOINT,
    wait: Annotated[bool, typer.Option("--wait", help="follow the run until it ends")] = False,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override a field: a.b=value")
    ] = None,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Start a run on a `cosim serve` server; prints its run id (--wait: follow it to the end)."""
    from bridge.zenoh_ctl import submit_run
    from sim.core.scenario import dump_scenario

    try:  # located errors here, before the server sees it
        config = load_scenario(file, list(set_ or []))
    except ScenarioError as exc:
        raise _scenario_error(exc) from None
    # with --set the server gets the resolved scenario, overrides applied, as `run` would
    text = dump_scenario(config) if set_ else file.read_text(encoding="utf-8")
    with _client(connect, zenoh_config) as session:
        with _control():
            run_id = submit_run(session, text)
        out.print(run_id, highlight=False)
        if wait:
            raise typer.Exit(_follow(session, run_id, config=config))


def _status_table(run_id: str, st: dict) -> Table:
    """One run's status as a two-column table; long values (the run folder's path) wrap
    onto further lines rather than being cut at the terminal's width."""
    table = Table(title=f"run {escape(run_id)}", show_header=False)
    table.add_column(no_wrap=True)
    table.add_column(overflow="fold")
    for key in ("state", "run_dir", "progress", "error", "exitcode", "pid"):
        value = st.get(key)
        if key == "progress":
            value = _progress_text(value or {})
        if value not in (None, ""):
            table.add_row(key, escape(str(value)))
    return table


@app.command()
def status(
    run_id: Annotated[str | None, typer.Argument(help="a run id (default: every run)")] = None,
    connect: ConnectOption = DEFAULT_ENDPOINT,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """The state of one run on a `cosim serve` server, or of every run it remembers."""
    from bridge.zenoh_ctl import list_runs, run_status

    with _client(connect, zenoh_config) as session, _control():
        if run_id is not None:
            out.print(_status_table(run_id, run_status(session, run_id)))
            return
        runs = list_runs(session)
    if not runs:
        out.print(f"no runs on the server at {connect}", highlight=False)
        return
    table = Table("run id", "state", "progress", title=f"runs on {escape(connect)}")
    table.columns[0].no_wrap = True  # whole, to copy into `cosim status ID`
    table.columns[0].min_width = max(len(st["run_id"]) for st in runs)
    for st in runs:
        state = st["state"]
        shown = f"[red]{state}[/red]" if state == "failed" else state
        table.add_row(escape(st["run_id"]), shown, escape(_progress_text(st.get("progress") or {})))
    out.print(table)


@app.command()
def cancel(
    run_id: Annotated[str, typer.Argument(help="the run id `cosim submit` printed")],
    connect: ConnectOption = DEFAULT_ENDPOINT,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Cancel a queued or running run on a `cosim serve` server."""
    from bridge.zenoh_ctl import cancel_run

    with _client(connect, zenoh_config) as session, _control():
        st = cancel_run(session, run_id)
    out.print(f"{run_id}: {st['state']}", highlight=False)


@app.command()
def record(
    keyexpr: KeyExprArgument = "cosim/**",
    connect: ConnectOption = DEFAULT_ENDPOINT,
    out_file: Annotated[Path, typer.Option("--out", help="MCAP file to write")] = Path(
        "recording.mcap"
    ),
    duration: Annotated[float | None, typer.Option(help="s, then stop", min=0)] = None,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Record the runs' frames from Zenoh until Ctrl-C, one MCAP file per run: --out while
    one run is seen; from a second run on, each run's file is <stem>-<run_id>.mcap."""
    from tools.record import record as run_recorder

    if out_file.exists():
        raise _fail(f"--out {out_file} already exists", EXIT_BAD_INPUT)
    if not out_file.parent.is_dir():
        raise _fail(f"--out {out_file}: folder {out_file.parent} does not exist", EXIT_BAD_INPUT)
    _check_keyexpr(keyexpr)
    with _zenoh_input():
        run_recorder(connect, out_file, keyexpr, config_file=zenoh_config, duration_s=duration)


@app.command()
def view(
    keyexpr: KeyExprArgument = "cosim/**",
    connect: ConnectOption = DEFAULT_ENDPOINT,
    save: Annotated[
        Path | None, typer.Option(help="write .rrd file(s) (one per run: NAME-<run_id>.rrd)")
    ] = None,
    rerun_url: Annotated[
        str | None,
        typer.Option(help="a running Rerun viewer, e.g. rerun+http://127.0.0.1:9876/proxy"),
    ] = None,
    spawn: Annotated[bool, typer.Option(help="start a Rerun viewer (needs a display)")] = False,
    foxglove: Annotated[
        bool,
        typer.Option(
            "--foxglove", help="serve the frames to the Foxglove app (WebSocket on --port)"
        ),
    ] = False,
    port: Annotated[
        int, typer.Option(help="--foxglove: WebSocket port (loopback)", min=0, max=65535)
    ] = 8765,
    duration: Annotated[float | None, typer.Option(help="s, then stop", min=0)] = None,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Live viewer: frames from Zenoh into Rerun or the Foxglove app (--foxglove).

    Rerun gets one recording per run; Foxglove gets the MCAP's topics and schemas."""
    from tools.viewer import view as run_viewer

    _check_keyexpr(keyexpr)
    if save is not None and not save.parent.is_dir():
        raise _fail(f"--save {save}: folder {save.parent} does not exist", EXIT_BAD_INPUT)
    if sum([save is not None, rerun_url is not None, spawn, foxglove]) != 1:
        raise _fail(
            "give exactly one of --save FILE.rrd, --rerun-url URL, --spawn, --foxglove",
            EXIT_BAD_INPUT,
        )
    import threading

    if foxglove:
        from bridge.foxglove_live import RUN_TOPICS

        live = _foxglove_server(port, RUN_TOPICS)
    else:
        live = None
    ready = threading.Event()
    target = save or rerun_url or (f"Foxglove at {live.url}" if live else "a spawned viewer")
    threading.Thread(
        target=lambda: (
            ready.wait()
            and err.print(f"viewing {keyexpr} from {connect} into {target} (Ctrl-C to stop)")
        ),
        daemon=True,
    ).start()
    try:
        with _zenoh_input():
            stats = run_viewer(
                connect,
                keyexpr,
                save=save,
                connect=rerun_url,
                spawn=spawn,
                foxglove=live,
                duration_s=duration,
                config_file=str(zenoh_config) if zenoh_config else None,
                ready=ready,
                say=lambda m: err.print(m, highlight=False, markup=False),
            )
    finally:
        if live is not None:
            live.close()
    runs = ", ".join(f"{run} ({n} frames)" for run, n in stats.frames.items()) or "no runs"
    err.print(f"viewed {runs}", highlight=False)  # Ctrl-C is the normal stop: exit 0


def _foxglove_server(port: int, advertise: tuple[tuple[str, str], ...] = ()):
    """The Foxglove WebSocket server on loopback `port` (0: a free one); exit 2 if it cannot
    start. Says where to point the Foxglove app."""
    from bridge.foxglove_live import FoxgloveLiveSink, FoxgloveServerError

    try:
        live = FoxgloveLiveSink(port=port, advertise=advertise)
    except FoxgloveServerError as exc:
        raise _fail(escape(str(exc)), EXIT_BAD_INPUT) from None
    err.print(
        f"foxglove: serving on {live.url} (Foxglove app: Open connection > Foxglove WebSocket)",
        highlight=False,
        markup=False,
    )
    return live


def _check_keyexpr(keyexpr: str) -> None:
    import zenoh

    try:
        zenoh.KeyExpr(keyexpr)
    except Exception as exc:
        from bridge.zenoh_session import zenoh_reason

        why = zenoh_reason(exc)
        raise _fail(f"{keyexpr!r} is not a Zenoh key expression ({why})", EXIT_BAD_INPUT) from None


def _verify_refusal(mcap_path: Path, run_dir: Path | None) -> str | None:
    """Why this recording cannot be verified, or None: only a completed run has something
    complete to compare (an interrupted or failed one stops part-way by design)."""
    from bridge.mcap_read import is_complete

    result_file = run_dir / "result.json" if run_dir is not None else None
    if result_file is not None and result_file.is_file():
        try:
            status = json.loads(result_file.read_text()).get("status")
        except ValueError:
            return f"{result_file} is not valid JSON"
        if status != "ok":
            return (
                f"{run_dir}: the run ended {status!r}, so its recording stops part-way; "
                "--verify compares completed runs (run the scenario again with `cosim run`)"
            )
    if not is_complete(mcap_path):
        return (
            f"{mcap_path} is truncated (the writer did not finish): --verify compares completed "
            "recordings (`cosim replay` still shows what it holds)"
        )
    return None


def _verify(mcap_path: Path, run_dir: Path | None) -> int:
    from bridge.mcap_read import read_attachment, read_frames
    from bridge.replay import frames_equal
    from sim.core.scenario import parse_scenario
    from tools.runner import RunOptions, run_config

    refusal = _verify_refusal(mcap_path, run_dir)
    if refusal is not None:
        raise _fail(refusal, EXIT_BAD_INPUT)
    meta = _metadata_of(mcap_path)
    try:
        text = read_attachment(mcap_path, "scenario.yaml").decode()
    except KeyError:
        raise _fail(
            f"{mcap_path} has no scenario.yaml attachment (a bag recorded before runs published "
            "their scenario?): verify the run folder or the run's own recording.mcap instead",
            EXIT_BAD_INPUT,
        ) from None
    try:
        config = parse_scenario(text, f"{mcap_path}:scenario.yaml")
    except ScenarioError as exc:
        raise _scenario_error(exc) from None
    err.print(
        f"re-running {config.name} (kind {config.kind}, seed {config.seed}) to compare",
        highlight=False,
    )
    with tempfile.TemporaryDirectory() as tmp:
        options = RunOptions(out=Path(tmp) / "run", rerun=False, plots=False)
        display = _progress_display()
        options.progress = display
        try:
            with display:
                redo = run_config(config, options)
        except KeyboardInterrupt:
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except Exception as exc:
            if os.environ.get("COSIM_DEBUG"):
                raise
            raise _fail(f"the re-run failed: {type(exc).__name__}: {exc}") from None
        recorded = list(read_frames(mcap_path))
        again = list(read_frames(redo.run_dir / "recording.mcap"))
        # a bag recorded over Zenoh keeps each topic's order, not the order across topics,
        # and may hold frames others published under the run's keys: the run's topics count
        per_topic = meta.get("source") == "zenoh"
        if per_topic:
            ours = {f.topic for f in again}
            foreign = sorted({f.topic for f in recorded} - ours)
            if foreign:
                out.print(f"note: not the run's, not compared: {', '.join(foreign)}")
                recorded = [f for f in recorded if f.topic in ours]
        diff = frames_equal(recorded, again, per_topic=per_topic)
        result_file = run_dir / "result.json" if run_dir is not None else None
        if diff is None and result_file is not None and result_file.is_file():
            old = json.loads(result_file.read_text())
            new = redo.result
            for key in ("scenario", "kind", "seed", "version", "status", "solutions"):
                if old.get(key) != json.loads(json.dumps(new.get(key))):
                    diff = f"result.json differs in {key!r}"
                    break
    if meta.get("version") and meta["version"] != redo.result["version"]:
        out.print(
            f"note: recorded with cosim {meta['version']}, re-run with {redo.result['version']}",
            highlight=False,
        )
    if diff is None:
        out.print(
            f"identical: every solution and frame of {mcap_path} was reproduced", highlight=False
        )
        return 0
    err.print(f"DIFFERENT: {diff}", highlight=False, markup=False)
    return 1


def main() -> None:  # pragma: no cover - console entry for `python -m tools.cli`
    try:
        app()
    except KeyboardInterrupt:
        sys.exit(EXIT_INTERRUPTED)


if __name__ == "__main__":  # pragma: no cover
    main()
