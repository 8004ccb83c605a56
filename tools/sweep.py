"""`cosim sweep`: one scenario run at many points of its parameters, each point a normal run.

A point is a list of `--set` overrides (`terrain.angle=0.1`, ...); each is run by
`tools.runner.run_config` into its own run folder `<sweep>/pNNNN` (so every kind works, and
each point's folder is what `cosim run` writes), and gives one row of the sweep table
(`sweep.parquet`, `sweep.csv`): the point's parameters, its status (ok, failed, invalid) and
error, the best value of each objective among the feasible solutions (in the tables named
with its SI unit, `best.angle_sum [rad]`, from the points' result.json), a digest of its
result.json less timing (`result_hash`: equal runs, equal digests), and timing.

Where the points run:

- locally, in-process with `workers=1`, else in a `concurrent.futures.ProcessPoolExecutor` of
  `workers` spawned processes;
- on an existing Dask distributed cluster (`dask.distributed.Client(address)`, futures
  streamed back with `as_completed`): the workers need the sweep folder (and the scenario's
  folder, for files it names) on a file system they share with this process.

A point's run depends only on the scenario, its overrides and the seed, never on which
worker ran it or in what order: the table of a Dask sweep equals the local one's except the
timing columns (`TIMING_COLUMNS`). A sweep started again in the same folder skips the points
whose run folder completed (a `.partial` one is run again), so an interrupted sweep resumes.
The folder is named after a hash of the scenario and the points, so the same command finds
the same folder again. A point runs in one process at a time (a lock file `.pNNNN.lock`
next to its folder): a sweep run again while the killed one's Dask workers still run its points
waits for them and keeps their rows. A Dask scheduler lost mid-sweep (its workers stop with
it) ends the sweep with `SchedulerLost`: the rows so far are in the table, the same command
run again once the cluster is back runs the rest.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import shutil
import socket
import time
from collections.abc import Callable, Generator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

if TYPE_CHECKING:
    from sim.core.scenario import Override

ROW_FILE = "sweep_row.json"
MANIFEST = "sweep.json"
#: columns that differ between two sweeps of the same points (where and how fast they ran)
TIMING_PREFIX = "time."
TIMING_COLUMNS = ("worker",)
#: topic of the finished points over Zenoh: cosim/<sweep_id>/sweep/point
ZENOH_TOPIC = "/sweep/point"
#: how local pool workers start: "spawn", a fresh interpreter (no locks or threads of this
#: process carried over); tests that have everything imported may fork
POOL_START = "spawn"


class SweepError(ValueError):
    """Bad sweep arguments (a grid that does not parse, a folder holding another sweep)."""


class SchedulerLost(ConnectionError):
    """The Dask scheduler went away mid-sweep: Dask cancels every unfinished point (and its
    workers stop), so the sweep stops; what it says is what to do."""


# -- the points --------------------------------------------------------------------------
def _value(text: str, option: str) -> Any:
    """A --grid value read as YAML, kept as JSON data (a date as its text): rows, the
    manifest and the table hold it as written."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise SweepError(f"{option}: {text!r} is not a YAML value ({exc})") from None
    return json.loads(json.dumps(value, default=str))


def parse_grid(text: str) -> tuple[str, list[Any]]:
    """`a.b=v1,v2,...` -> ("a.b", [v1, v2, ...]); each value read as YAML (numbers, words)."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or not raw.strip():
        raise SweepError(f"--grid {text}: expected a.b=v1,v2,...")
    values = [_value(v.strip(), f"--grid {text}") for v in raw.split(",") if v.strip()]
    if not values:
        raise SweepError(f"--grid {text}: no values")
    return key, values


def parse_range(text: str) -> tuple[str, float, float]:
    """`a.b=lo:hi` -> ("a.b", lo, hi) with lo < hi."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    lo_text, colon, hi_text = raw.partition(":")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        lo = hi = float("nan")
    if not sep or not key or not colon or not (lo < hi):
        raise SweepError(f"--range {text}: expected a.b=lo:hi with lo < hi")
    return key, lo, hi


def grid_points(grids: list[tuple[str, list[Any]]]) -> list[dict[str, Any]]:
    """Every combination, the last --grid varying fastest."""
    keys = [k for k, _ in grids]
    if len(set(keys)) != len(keys):
        raise SweepError("a parameter is given twice")
    return [
        dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(v for _, v in grids))
    ]


def random_points(
    n: int, ranges: list[tuple[str, float, float]], seed: int
) -> list[dict[str, Any]]:
    """n points drawn uniformly in the ranges from `numpy.random.default_rng(seed)`."""
    keys = [k for k, _, _ in ranges]
    if len(set(keys)) != len(keys):
        raise SweepError("a parameter is given twice")
    rng = np.random.default_rng(seed)
    lo = np.array([r[1] for r in ranges])
    hi = np.array([r[2] for r in ranges])
    draws = lo + (hi - lo) * rng.random((n, len(ranges)))
    return [{k: float(v) for k, v in zip(keys, row, strict=True)} for row in draws]


def overrides_of(params: dict[str, Any]) -> list[str]:
    """A point's parameters as `--set` overrides (values as YAML, so lists and words work)."""
    return [f"{k}={json.dumps(v)}" for k, v in params.items()]


# -- one point ---------------------------------------------------------------------------
@dataclass(frozen=True)
class PointJob:
    """Everything a worker needs to run one point (plain data: it is pickled to workers)."""

    index: int
    params: dict[str, Any]
    scenario_text: str
    scenario_file: str
    scenario_dir: str | None
    overrides: tuple[str, ...]  # the sweep's own --set, then the point's
    run_dir: str
    mcap: bool = True
    rerun: bool = False
    plots: bool = True
    option: str = "--grid"  # the option that gave the point's values, named in its errors


def labelled(overrides: list[str], n_point: int, option: str) -> list[str | Override]:
    """The overrides with the point's own (the last `n_point`) labelled as the option that
    gave them, so a bad value is reported as `--grid a=x`, not as `--set a=x`."""
    from sim.core.scenario import Override

    cut = len(overrides) - n_point
    return [*overrides[:cut], *(Override(t, f"{option} {t}") for t in overrides[cut:])]


def _best(result: dict[str, Any], senses: dict[str, str]) -> dict[str, Any]:
    """Best value of each objective among the feasible solutions (None if there is none)."""
    out: dict[str, Any] = {}
    feasible = [s for s in result.get("solutions", []) if s.get("feasible")]
    for name, sense in senses.items():
        vals = [s["objectives"][name] for s in feasible if name in s.get("objectives", {})]
        out[f"best.{name}"] = (max(vals) if sense == "max" else min(vals)) if vals else None
    return out


def run_point(job: PointJob) -> dict[str, Any]:
    """Run one point into `job.run_dir` and return its row; never raises for a bad point (the
    row carries status and error). A point run before gives its stored row (run again only
    if its folder has none). Safe to call in any process: imports happen here."""
    t0, c0 = time.perf_counter(), time.process_time()
    row: dict[str, Any] = {"point": job.index, "folder": Path(job.run_dir).name, **job.params}
    row |= {"status": "ok", "error": None, "feasible": None, "solutions": None}
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    run_dir = Path(job.run_dir)
    with _point_lock(run_dir):
        return _run_locked(job, row, run_dir, t0, c0)


@contextmanager
def _point_lock(run_dir: Path) -> Generator[None, None, None]:
    """Hold `.<name>.lock` beside the run folder (flock: released when its process dies,
    however it dies)."""
    try:
        import fcntl
    except ImportError:  # no flock here: points of one sweep must not run twice at once
        yield
        return
    with open(run_dir.with_name(f".{run_dir.name}.lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _run_locked(
    job: PointJob, row: dict[str, Any], run_dir: Path, t0: float, c0: float
) -> dict[str, Any]:
    from sim.core.scenario import ScenarioError, parse_scenario
    from tools.runner import RunOptions, run_config

    if (run_dir / ROW_FILE).is_file():  # run already: Dask runs a point again whose worker
        return json.loads((run_dir / ROW_FILE).read_text())  # died holding its row
    partial = run_dir.with_name(run_dir.name + ".partial")
    try:
        overrides = labelled(list(job.overrides), len(job.params), job.option)
        config = parse_scenario(job.scenario_text, job.scenario_file, overrides, job.scenario_dir)
    except ScenarioError as exc:
        return row | {"status": "invalid", "error": str(exc)} | _timing(t0, c0, {})
    if partial.exists():  # an interrupted or failed try: run it again
        shutil.rmtree(partial)
    if run_dir.exists():  # completed but its row never written: run again
        shutil.rmtree(run_dir)
    options = RunOptions(out=run_dir, mcap=job.mcap, rerun=job.rerun, plots=job.plots)
    try:
        outcome = run_config(config, options)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:
        return (
            row
            | {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
            | _timing(t0, c0, {})
        )
    result = outcome.result
    problem = outcome.kind.problem
    senses = {o.name: o.sense for o in problem.objectives} if problem is not None else {}
    sols = result.get("solutions", [])
    row |= _best(result, senses)
    row["feasible"] = any(s.get("feasible") for s in sols)
    row["solutions"] = len(sols)
    # the simulations' verdicts (a kind's check without one, e.g. a measurement, gives none)
    verdicts = [(s.get("verification") or {}).get("passed") for s in sols]
    verified = [v for v in verdicts if v is not None]
    row["passed"] = (all(v is True for v in verified)) if verified else None
    row["result_hash"] = result_hash(result)
    row |= _timing(t0, c0, result.get("timing", {}))
    (run_dir / ROW_FILE).write_text(json.dumps(row, indent=1, allow_nan=False) + "\n")
    return row


def result_hash(result: dict[str, Any]) -> str:
    """A digest of result.json less its timing: equal for two runs of one point (same
    scenario, overrides and seed), wherever they ran."""
    kept = {k: v for k, v in result.items() if k != "timing"}
    blob = json.dumps(kept, sort_keys=True, allow_nan=False, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _timing(t0: float, c0: float, timing: dict[str, float]) -> dict[str, Any]:
    out = {f"{TIMING_PREFIX}{k}": float(v) for k, v in sorted(timing.items())}
    out[f"{TIMING_PREFIX}wall_s"] = time.perf_counter() - t0
    out[f"{TIMING_PREFIX}cpu_s"] = time.process_time() - c0
    return out


# -- the sweep ---------------------------------------------------------------------------
@dataclass
class SweepPlan:
    sweep_dir: Path
    sweep_id: str
    jobs: list[PointJob]
    done: dict[int, dict[str, Any]] = field(default_factory=dict)  # rows of completed points

    @property
    def todo(self) -> list[PointJob]:
        return [j for j in self.jobs if j.index not in self.done]


def sweep_hash(scenario_text: str, overrides: list[str], points: list[dict[str, Any]]) -> str:
    blob = json.dumps([scenario_text, overrides, points], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def plan_sweep(
    scenario: Path,
    points: list[dict[str, Any]],
    *,
    overrides: list[str] | None = None,
    out: Path | None = None,
    runs_dir: Path = Path("runs"),
    mcap: bool = True,
    rerun: bool = False,
    plots: bool = True,
    option: str = "--grid",
) -> SweepPlan:
    """The sweep folder (made or found again) and the points still to run. The scenario
    must validate at one point at least (its name names the folder; ScenarioError
    otherwise, with the first point's issues); each point is validated by its worker (a point
    whose values the schema refuses is a row of status 'invalid'). `option` is what gave the
    points (`--grid`, `--range`): errors in their values name it."""
    from sim.core.scenario import ScenarioError, load_scenario

    if not points:
        raise SweepError("no points: give --grid or --random N with --range")
    overrides = list(overrides or [])
    config, first = None, None
    for params in points:
        try:
            point = overrides_of(params)
            config = load_scenario(scenario, labelled(overrides + point, len(point), option))
            break
        except ScenarioError as exc:
            first = first or exc
    if config is None:
        assert first is not None
        raise first
    text = scenario.read_text()
    digest = sweep_hash(text, overrides, points)
    sweep_id = f"{config.name}-sweep-{digest}"
    sweep_dir = Path(out) if out is not None else Path(runs_dir) / sweep_id
    manifest = {
        "sweep_id": sweep_id,
        "scenario": str(scenario),
        "hash": digest,
        "overrides": overrides,
        "points": points,
    }
    found = sweep_dir / MANIFEST
    if found.is_file():
        old = json.loads(found.read_text())
        if old.get("hash") != digest:
            raise SweepError(
                f"{sweep_dir} holds another sweep ({old.get('sweep_id')}); give a new --out"
            )
        sweep_id = old["sweep_id"]
    elif sweep_dir.exists() and any(sweep_dir.iterdir()):
        raise SweepError(f"{sweep_dir} exists and is not a sweep folder")
    sweep_dir.mkdir(parents=True, exist_ok=True)
    found.write_text(json.dumps(manifest, indent=1, default=str) + "\n")
    width = max(4, len(str(len(points) - 1)))
    jobs, done = [], {}
    base, scenario_dir = sweep_dir.resolve(), str(scenario.resolve().parent)
    for i, params in enumerate(points):
        run_dir = base / f"p{i:0{width}d}"
        job = PointJob(
            index=i,
            params=params,
            scenario_text=text,
            scenario_file=str(scenario),
            scenario_dir=scenario_dir,
            overrides=tuple(overrides + overrides_of(params)),
            run_dir=str(run_dir),
            mcap=mcap,
            rerun=rerun,
            plots=plots,
            option=option,
        )
        jobs.append(job)
        row_file = run_dir / ROW_FILE
        if row_file.is_file():
            done[i] = json.loads(row_file.read_text())
        elif run_dir.exists():  # completed but its row never written: run again
            shutil.rmtree(run_dir)
    return SweepPlan(sweep_dir=sweep_dir, sweep_id=sweep_id, jobs=jobs, done=done)


OnRow = Callable[[dict[str, Any], int, int], None]


def _local(jobs: list[PointJob], workers: int) -> Generator[dict[str, Any], None, None]:
    """Rows of the jobs, in-process (`workers <= 1`) or from a pool of spawned processes.

    A process that dies (os._exit, SIGKILL, out of memory) breaks the whole pool: every
    unfinished point fails with BrokenProcessPool, not just the one that killed it. Those
    points are run again: the ones that had started (their `.partial` folder exists) or that
    broke a pool twice each alone in a pool of one (if that breaks, it was this point: a
    failed row), the others together in a fresh pool."""
    if workers <= 1:
        for job in jobs:
            yield run_point(job)
        return
    strikes: dict[int, int] = {}
    todo = list(jobs)
    while todo:
        alone = [j for j in todo if strikes.get(j.index, 0) > (0 if _started(j) else 1)]
        for job in alone:
            yield from _pool_round([job], 1, alone=True)
        rest = [j for j in todo if j not in alone]
        todo = []
        if rest:
            todo = yield from _pool_round(rest, workers, alone=False)
            for job in todo:
                strikes[job.index] = strikes.get(job.index, 0) + 1


def _started(job: PointJob) -> bool:
    return Path(job.run_dir + ".partial").exists()


def _pool_round(
    jobs: list[PointJob], workers: int, *, alone: bool
) -> Generator[dict[str, Any], None, list[PointJob]]:
    """Rows of the jobs from one pool; returns the jobs a broken pool left unfinished (none
    when `alone`: then a broken pool is that job's failed row)."""
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context(POOL_START))
    futures = {pool.submit(run_point, job): job for job in jobs}
    broken: list[PointJob] = []
    try:
        for fut in as_completed(futures):
            if not alone and isinstance(fut.exception(), BrokenProcessPool):
                broken.append(futures[fut])
            else:
                yield _collect(fut, futures[fut])
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return sorted(broken, key=lambda j: j.index)


def _dask(jobs: list[PointJob], address: str) -> Generator[dict[str, Any], None, None]:
    from dask.distributed import Client
    from dask.distributed import as_completed as dask_completed

    with _quiet_reconnect(), Client(address) as client:
        futures = client.map(run_point, jobs, pure=False)
        by_key = {f.key: job for f, job in zip(futures, jobs, strict=True)}
        ended: set[int] = set()
        try:
            for fut in dask_completed(futures):
                job = by_key[fut.key]
                try:
                    row = fut.result()
                except Exception as exc:
                    if _lost(fut):  # Dask cancelled every unfinished point: keep what finished
                        yield from _stored_rows(jobs, ended)
                        raise SchedulerLost(
                            f"lost the Dask scheduler at {address} with "
                            f"{len(jobs) - len(ended)} point(s) not finished; the finished "
                            "ones are kept: start the scheduler and workers again, then run "
                            "the same command to run the rest"
                        ) from None
                    row = _stored_row(job) or _failed_row(job, exc)
                ended.add(job.index)
                yield row
        finally:
            client.cancel(futures)


def _lost(fut: Any) -> bool:
    """Whether Dask cancelled the future because the client lost its scheduler."""
    from distributed.client import FutureCancelledError

    if not fut.cancelled():
        return False
    try:
        fut.result()  # cancelled: raises at once
    except FutureCancelledError as exc:
        return exc.reason == "scheduler-connection-lost"
    except Exception:
        return False
    return False


@contextmanager
def _quiet_reconnect() -> Generator[None, None, None]:
    """No traceback from the Dask client's failed reconnects to a lost scheduler (logged at
    ERROR level): the sweep says what happened, and what to do, in one line."""
    import asyncio
    import logging

    def keep(record: logging.LogRecord) -> bool:
        exc = record.exc_info[1] if record.exc_info else None
        return not isinstance(exc, (asyncio.CancelledError, OSError))

    logger = logging.getLogger("distributed.client")
    logger.addFilter(keep)
    try:
        yield
    finally:
        logger.removeFilter(keep)


def _collect(fut: Any, job: PointJob) -> dict[str, Any]:
    """A finished future's row; a worker that died gives a failed row naming why."""
    try:
        return fut.result()
    except Exception as exc:
        return _failed_row(job, exc)


def _failed_row(job: PointJob, exc: BaseException) -> dict[str, Any]:
    row = {"point": job.index, "folder": Path(job.run_dir).name, **job.params}
    return row | {"status": "failed", "error": f"worker: {type(exc).__name__}: {exc}"}


def _stored_row(job: PointJob) -> dict[str, Any] | None:
    """The row a completed point wrote into its folder (None if it has none): a point whose
    result could not be fetched (its worker or the scheduler gone since) is still done."""
    try:
        return json.loads((Path(job.run_dir) / ROW_FILE).read_text())
    except (OSError, ValueError):  # none, or not readable: the point is not done
        return None


def _stored_rows(jobs: list[PointJob], ended: set[int]) -> Generator[dict[str, Any], None, None]:
    for job in jobs:
        row = None if job.index in ended else _stored_row(job)
        if row is not None:
            ended.add(job.index)
            yield row


def run_sweep(
    plan: SweepPlan,
    *,
    workers: int = 1,
    dask: str | None = None,
    on_row: OnRow | None = None,
    publish: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run the points still to do; every finished point goes to `on_row(row, done, total)`
    and `publish(row)`; the table and the picture are written at the end, and also when the
    sweep is interrupted (Ctrl-C: the rows so far)."""
    rows = dict(plan.done)
    total = len(plan.jobs)
    if on_row is not None:
        for row in sorted(rows.values(), key=lambda r: r["point"]):
            on_row(row | {"skipped": True}, len(rows), total)
    todo = plan.todo
    stream = _dask(todo, dask) if dask else _local(todo, workers)
    try:
        for row in stream:
            rows[row["point"]] = row
            if publish is not None:
                publish(row)
            if on_row is not None:
                on_row(row, len(rows), total)
    finally:
        stream.close()  # now, not when collected: the pool or Dask cancels what is left
        ordered = [rows[i] for i in sorted(rows)]
        objectives = objectives_of(plan.sweep_dir, ordered)
        write_table(plan.sweep_dir, ordered, objectives)
        if ordered:
            from tools.sweep_plot import sweep_figure

            params = list(plan.jobs[0].params) if plan.jobs else []
            sweep_figure(plan.sweep_dir / "sweep.png", ordered, params, objectives)
    return [rows[i] for i in sorted(rows)]


def objectives_of(sweep_dir: Path, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The objectives (name, sense, SI unit, label) as the first ok point's result.json
    lists them; [] when no point ran or its result.json has none."""
    for row in rows:
        if row.get("status") != "ok" or not row.get("folder"):
            continue
        try:
            result = json.loads((Path(sweep_dir) / row["folder"] / "result.json").read_text())
        except (OSError, ValueError):
            continue
        if result.get("objectives"):
            return list(result["objectives"])
    return []


def best_column(name: str, unit: str) -> str:
    """A best-objective column of the tables: `best.angle_sum [rad]` (SI, as result.json)."""
    return f"best.{name} [{unit}]" if unit else f"best.{name}"


def table(rows: list[dict[str, Any]], objectives: list[dict[str, Any]] | None = None):
    """The rows as a pandas DataFrame, point order, columns: point, folder, parameters,
    status, error, objectives (their SI unit in the name when `objectives` gives one), the
    rest, timing last."""
    import pandas as pd

    df = pd.DataFrame(rows).sort_values("point").reset_index(drop=True)
    if "skipped" in df:
        df = df.drop(columns="skipped")
    for c in df.columns:  # a column of mixed types (0.1 and "bad"): text, for parquet
        kinds = {type(v) for v in df[c] if v is not None and v == v}
        if len(kinds) > 1 and not kinds <= {int, float, bool}:
            df[c] = df[c].map(lambda v: v if v is None or v != v else str(v))
    timing = [c for c in df.columns if c.startswith(TIMING_PREFIX) or c in TIMING_COLUMNS]
    rest = [c for c in df.columns if c not in timing]
    units = {o["name"]: o.get("unit", "") for o in objectives or []}
    names = {f"best.{n}": best_column(n, u) for n, u in units.items()}
    return df[rest + sorted(timing)].rename(columns=names)


def write_table(
    sweep_dir: Path, rows: list[dict[str, Any]], objectives: list[dict[str, Any]] | None = None
) -> None:
    """sweep.parquet and sweep.csv (written next to each other, each atomically)."""
    if not rows:
        return
    df = table(rows, objectives)
    for name, write in (
        ("sweep.parquet", lambda p: df.to_parquet(p, index=False)),
        ("sweep.csv", lambda p: df.to_csv(p, index=False)),
    ):
        tmp = sweep_dir / (name + ".tmp")
        write(tmp)
        os.replace(tmp, sweep_dir / name)


def without_timing(df):
    """The table less the columns that depend on where and how fast points ran."""
    drop = [c for c in df.columns if c.startswith(TIMING_PREFIX) or c in TIMING_COLUMNS]
    return df.drop(columns=drop)
