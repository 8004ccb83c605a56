"""`cosim`: the command line (typer + rich). Exit codes: 0 ok, 2 bad input, 1 other, 130 Ctrl-C."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from sim.scenario import ScenarioError, load_scenario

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
    files = sorted(folder.glob("*.yaml")) if folder.is_dir() else []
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
            out.print(f"{f}: ok ({cfg.kind})", highlight=False)
        except ScenarioError as exc:
            bad = True
            for issue in exc.issues:
                err.print(str(issue), highlight=False, markup=False, soft_wrap=True)
    if bad:
        raise typer.Exit(EXIT_BAD_INPUT)


def _progress_bar() -> Progress:
    return Progress(
        TextColumn("{task.description:<8}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err,
        transient=False,
    )


def _summary(result: dict, run_dir: Path) -> None:
    if result["kind"] != "grasp":
        _swarm_summary(result, run_dir)
        return
    sols = result["solutions"]
    shown = [s for s in sols if s["stage"] == "refined" or s.get("verification")] or sols[:8]
    names = list(sols[0]["objectives"]) if sols else []
    table = Table(title=f"{result['scenario']} (seed {result['seed']}): {len(sols)} solutions")
    table.add_column("#", justify="right")
    table.add_column("stage")
    for n in names:
        table.add_column(n.replace("_", " "), justify="right")
    table.add_column("feas.")
    table.add_column("Exudyn")
    table.add_column("disp", justify="right")
    table.add_column("rot", justify="right")
    table.caption = "angles in degrees, displacement (disp) in mm; Exudyn: the disturbance check"
    for s in shown:
        i = sols.index(s)
        vals = [
            f"{(v * 57.29577951308232 if k == 'angle_sum' else v):.3g}"
            for k, v in s["objectives"].items()
        ]
        ver = s.get("verification")
        check = ["", "", ""]
        if ver:
            check = [
                "holds" if ver["passed"] else "[red]FAILS[/red]",
                f"{ver['max_displacement'] * 1e3:.3g}",
                f"{ver['max_rotation'] * 57.2958:.2g}",
            ]
        table.add_row(str(i), s["stage"], *vals, "yes" if s["feasible"] else "no", *check)
    _footer(table, result, run_dir, "verify")


def _swarm_summary(result: dict, run_dir: Path) -> None:
    """The swarm kinds: what the simulation of the chosen placement gave."""
    chosen = next((s for s in result["solutions"] if s.get("verification")), None)
    sim = chosen["verification"] if chosen else None
    table = Table(title=f"{result['scenario']} (seed {result['seed']})", show_header=False)
    robots = result.get("robots") or {}
    rows = [("robots", str(robots.get("count", "")))]
    if chosen is not None and not chosen["feasible"]:
        rows.append(
            ("placement", "[red]INFEASIBLE: none met the constraints; ran the least bad[/red]")
        )
    if sim:

        def fmt(v, unit=""):
            return "-" if v is None else f"{v:.3g}{unit}"

        rows += [
            (
                "captured",
                "at the start (push)"
                if result["kind"] == "push"
                else f"{sim['captured']} at {fmt(sim.get('capture_time'), ' s')}",
            ),
            ("sim time", fmt(sim["sim_time"], " s")),
            ("energy", fmt(sim["energy_J"], " J")),
            ("avoidance events", str(sim["avoidance_events"])),
            (
                "max penetration",
                ", ".join(f"{k} {v * 1e3:.2g} mm" for k, v in sim["max_penetration"].items()),
            ),
        ]
        if sim.get("lockstep"):
            held = sim["lockstep"]
            rows.append(
                (
                    "lock-step",
                    f"[red]agent silent: {held['held_steps']} steps held from step "
                    f"{held['first_held_step']}[/red]",
                )
            )
        if "min_obstacle_gap" in sim:
            rows.append(("min obstacle gap", fmt(sim["min_obstacle_gap"], " m")))
        if "reached" in sim:
            rows += [
                ("goal reached", "yes" if sim["reached"] else "[red]NO[/red]"),
                ("final distance", fmt(sim["final_distance"], " m")),
                *(
                    [("heading error", fmt(sim["heading_error"], " rad"))]
                    if "heading_error" in sim
                    else []
                ),
                ("push time", fmt(sim.get("push_time"), " s")),
                ("decisions / repositions", f"{sim['decisions']} / {sim['repositions']}"),
            ]
    for k, v in rows:
        table.add_row(k, v)
    _footer(table, result, run_dir, "simulation")


def _footer(table: Table, result: dict, run_dir: Path, sim_label: str) -> None:
    out.print(table)
    t = result.get("timing", {})
    out.print(
        f"GA {t.get('ga_s', 0):.2f} s ({int(t.get('ga_evals', 0))} evaluations), refine "
        f"{t.get('refine_s', 0):.2f} s, {sim_label} {t.get('verify_s', 0):.2f} s",
        highlight=False,
    )
    out.print(f"run folder: {run_dir}", highlight=False)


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
            "endpoint (tcp/127.0.0.1:7447) or 'embedded' for an in-process loopback router"
        ),
    ] = None,
    zenoh_config: ZenohConfigOption = None,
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
    lockstep = getattr(config, "controller", None)
    if lockstep is not None and lockstep.kind == "zenoh" and not zenoh:
        raise _fail(
            f"{file}: controller.kind is zenoh (lock-step): give --zenoh ENDPOINT", EXIT_BAD_INPUT
        )
    opened = _open_zenoh(zenoh, zenoh_config, options) if zenoh else None
    try:
        if opened is not None:
            _attach_lockstep(config, opened.session, options)
        outcome = _run_with_progress(config, options)
    finally:
        if options.controller is not None:
            options.controller.close()
        if opened is not None:
            opened.close()
    _summary(outcome.result, outcome.run_dir)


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
    if endpoint == "embedded":
        err.print(f"zenoh: embedded router listening on {opened.endpoint}", highlight=False)
    err.print(f"zenoh: streaming to cosim/{options.run_id}/**", highlight=False)
    options.sink_factories.append(lambda run_id: ZenohSink(opened.session, run_id))
    return opened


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
            f"{ctl.wait_s:g} s (start e.g. `python -m tools.swarm_agent SCENARIO --connect "
            "ENDPOINT` first)"
        )


def _run_with_progress(config, options):
    from tools.runner import run_config

    bar = _progress_bar()
    tasks: dict[str, int] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if stage not in tasks:
            tasks[stage] = bar.add_task(stage, total=total)
        bar.update(tasks[stage], completed=done, total=total)

    options.progress = progress
    try:
        with bar:
            return run_config(config, options)
    except KeyboardInterrupt:
        err.print("interrupted: recordings closed, run folder left as .partial")
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except Exception as exc:  # a run that fails says why, without a traceback
        if os.environ.get("COSIM_DEBUG"):
            raise
        raise _fail(f"run failed: {type(exc).__name__}: {exc}") from None


_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _mcap_of(path: Path) -> Path:
    """The recording of a run folder or an MCAP file; exit 2 when it is neither."""
    if path.is_dir():
        path = path / "recording.mcap"
    if not path.is_file():
        raise _fail(f"no MCAP recording at {path}", EXIT_BAD_INPUT)
    try:
        with open(path, "rb") as f:
            magic = f.read(len(_MCAP_MAGIC))
    except OSError as exc:
        raise _fail(f"{path}: {exc.strerror or exc}", EXIT_BAD_INPUT) from None
    if magic != _MCAP_MAGIC:
        raise _fail(f"{path} is not an MCAP file (no MCAP magic at its start)", EXIT_BAD_INPUT)
    return path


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
    """Replay a recording into Rerun or onto Zenoh, or re-simulate it and check it is identical."""
    path = _mcap_of(source)
    if verify:
        raise typer.Exit(_verify(path, source if source.is_dir() else None))
    if to not in ("rerun", "zenoh"):
        raise _fail(f"--to {to}: use 'rerun' or 'zenoh'", EXIT_BAD_INPUT)
    from bridge.mcap_read import read_metadata

    if to == "zenoh":
        raise typer.Exit(_replay_to_zenoh(path, connect, zenoh_config, speed))
    from bridge.replay import replay_to_rerun

    target = out_file or path.with_name(path.stem + ".replay.rrd")
    run_id = read_metadata(path).get("run_id", path.stem)
    n = replay_to_rerun(path, target, recording_id=run_id)
    out.print(f"replayed {n} frames from {path} into {target}", highlight=False)


def _replay_to_zenoh(path: Path, endpoint: str, config_file: Path | None, speed: float) -> int:
    from bridge.mcap_read import read_metadata
    from bridge.zenoh_replay import replay as replay_frames
    from bridge.zenoh_session import open_session
    from bridge.zenoh_sink import ZenohSink

    run_id = read_metadata(path).get("run_id", path.stem)
    with _zenoh_input():
        opened = open_session(endpoint, config_file)
    try:
        err.print(
            f"replaying {path} to cosim/{run_id}/** via {opened.endpoint} at {speed:g}x",
            highlight=False,
        )
        with ZenohSink(opened.session, run_id) as sink:
            n = replay_frames(path, sink, speed=speed)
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
    """Record the frames of one run from Zenoh into an MCAP file until Ctrl-C."""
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
    duration: Annotated[float | None, typer.Option(help="s, then stop", min=0)] = None,
    zenoh_config: ZenohConfigOption = None,
) -> None:
    """Live viewer: frames from Zenoh into Rerun as they arrive, one recording per run."""
    from tools.viewer import view as run_viewer

    _check_keyexpr(keyexpr)
    if save is not None and not save.parent.is_dir():
        raise _fail(f"--save {save}: folder {save.parent} does not exist", EXIT_BAD_INPUT)
    if sum([save is not None, rerun_url is not None, spawn]) != 1:
        raise _fail("give exactly one of --save FILE.rrd, --rerun-url URL, --spawn", EXIT_BAD_INPUT)
    import threading

    ready = threading.Event()
    target = save or rerun_url or "a spawned viewer"
    threading.Thread(
        target=lambda: (
            ready.wait()
            and err.print(f"viewing {keyexpr} from {connect} into {target} (Ctrl-C to stop)")
        ),
        daemon=True,
    ).start()
    with _zenoh_input():
        stats = run_viewer(
            connect,
            keyexpr,
            save=save,
            connect=rerun_url,
            spawn=spawn,
            duration_s=duration,
            config_file=str(zenoh_config) if zenoh_config else None,
            ready=ready,
        )
    runs = ", ".join(f"{run} ({n} frames)" for run, n in stats.frames.items()) or "no runs"
    err.print(f"viewed {runs}", highlight=False)  # Ctrl-C is the normal stop: exit 0


def _check_keyexpr(keyexpr: str) -> None:
    import zenoh

    try:
        zenoh.KeyExpr(keyexpr)
    except Exception as exc:
        why = str(exc).split(" at /")[0]  # drop zenoh's Rust source location
        raise _fail(f"{keyexpr!r} is not a Zenoh key expression ({why})", EXIT_BAD_INPUT) from None


def _verify(mcap_path: Path, run_dir: Path | None) -> int:
    from bridge.mcap_read import read_attachment, read_frames, read_metadata
    from bridge.replay import frames_equal
    from sim.scenario import parse_scenario
    from tools.runner import RunOptions, run_config

    meta = read_metadata(mcap_path)
    try:
        text = read_attachment(mcap_path, "scenario.yaml").decode()
    except KeyError:
        raise _fail(
            f"{mcap_path} has no scenario.yaml attachment (recorded over Zenoh?): verify the "
            "run folder or the run's own recording.mcap instead",
            EXIT_BAD_INPUT,
        ) from None
    config = parse_scenario(text, f"{mcap_path}:scenario.yaml")
    with tempfile.TemporaryDirectory() as tmp:
        redo = run_config(config, RunOptions(out=Path(tmp) / "run", rerun=False, plots=False))
        diff = frames_equal(read_frames(mcap_path), read_frames(redo.run_dir / "recording.mcap"))
        if diff is None and run_dir is not None and (run_dir / "result.json").is_file():
            old = json.loads((run_dir / "result.json").read_text())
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
