"""One run, end to end: load → GA → refine → simulate → sinks → run folder.

The runner owns the order of the steps and the run folder; the kind owns the physics, optim/
the search, bridge/ the recordings. The folder is `<dir>.partial` until the run completes.
"""

from __future__ import annotations

import copy
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from bridge.mcap_sink import McapSink
from bridge.rerun_process import RerunProcessSink
from bridge.sink import FanOut, Sink
from optim.exact import choose_optimiser, solve_exact, subset_count
from optim.ga import GenerationReport, evaluate_seeds, run_ga
from optim.quality import front_quality, normalised_hv, normaliser
from optim.refine import refine_stages
from optim.result import GAResult
from optim.select import hypervolume, spread, unique_rows
from optim.single import SingleObjective
from sim.core import interrupt, registry
from sim.core.config import ScenarioBase
from sim.core.frames import Frame, seconds_to_ns
from sim.core.kind import Kind
from sim.core.problem import Problem
from sim.core.progress import reporting
from sim.core.scenario import Override, dump_scenario, load_scenario, parse_scenario
from sim.core.verdict import verdict_of
from tools.pictures import PicturesBeside
from tools.yardstick import ExactBeside

Progress = Callable[[str, int, int], None]


def cosim_version() -> str:
    try:
        return version("cosim")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "0+unknown"


@dataclass
class RunOptions:
    seed: int | None = None
    out: Path | None = None
    overrides: list[str] = field(default_factory=list)
    mcap: bool = True
    rerun: bool = True
    plots: bool = True
    runs_dir: Path = Path("runs")
    extra_sinks: list[Sink] = field(default_factory=list)
    # sinks that need the run id (e.g. a Zenoh stream under cosim/<run_id>/...)
    sink_factories: list[Callable[[str], Sink]] = field(default_factory=list)
    run_id: str | None = None  # default: <name>-<UTC stamp>-s<seed>
    controller: Any = None  # handed to kinds that take one (lock-step co-simulation)
    kind: Kind | None = None  # the kind instance to run (the checker's, watched); default: new
    progress: Progress | None = None


@dataclass
class RunOutcome:
    run_dir: Path
    result: dict[str, Any]
    kind: Kind  # for the summary tables (`kind.summary(result)`)


def run_id_for(name: str, seed: int, now: datetime | None = None) -> str:
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%d-%H%M%S")
    return f"{name}-{stamp}-s{seed}"


def load_config(path: str | Path, options: RunOptions) -> ScenarioBase:
    """The validated scenario with overrides (and --seed) applied."""
    overrides: list[str | Override] = list(options.overrides)
    if options.seed is not None:
        overrides.append(Override(f"seed={options.seed}", f"--seed {options.seed}"))
    return load_scenario(path, overrides)


def run_scenario(path: str | Path, options: RunOptions) -> RunOutcome:
    """Run a scenario file; see `run_config`."""
    return run_config(load_config(path, options), options)


def run_text(text: str, options: RunOptions, file: str = "<scenario>") -> RunOutcome:
    """Run scenario YAML text (e.g. received over Zenoh)."""
    return run_config(parse_scenario(text, file, options.overrides), options)


def run_config(config: ScenarioBase, options: RunOptions) -> RunOutcome:
    """Run a validated scenario and write its run folder.

    Ctrl-C is deferred to safe points (`sim.core.interrupt`): the recordings are closed, the
    folder stays `.partial` with `"status": "interrupted"`, and KeyboardInterrupt is raised.
    """
    with interrupt.deferred():
        return _run_config(config, options)


def _progress(options: RunOptions) -> Progress:
    return options.progress or (lambda stage, done, total: None)


def _run_config(config: ScenarioBase, options: RunOptions) -> RunOutcome:
    run_id = options.run_id or run_id_for(config.name, config.seed)
    final_dir = Path(options.out) if options.out else Path(options.runs_dir) / run_id
    if final_dir.exists():
        raise FileExistsError(f"run folder {final_dir} already exists")
    kind: Kind = options.kind or registry.kind_class(config.kind)(config)
    # the kind's facts (object outline, robot radius, ...) so a recording draws without code
    facts = json.dumps(kind.describe(), indent=1, sort_keys=True).encode()
    work_dir = final_dir.with_name(final_dir.name + ".partial")
    work_dir.mkdir(parents=True, exist_ok=False)
    scenario_text = dump_scenario(config)
    (work_dir / "scenario.yaml").write_text(scenario_text)

    # the yardstick's child process first: its start-up overlaps the recordings' set-up
    problem = kind.problem
    wanted = _exact_wanted(config, problem) if problem is not None else None
    beside = ExactBeside(config) if wanted == "yardstick" else None
    # the pictures' child too: it imports matplotlib while the GA runs
    pictures = PicturesBeside(config.kind, work_dir) if options.plots else None

    meta = {"scenario": config.name, "kind": config.kind, "seed": str(config.seed)}
    meta |= {"version": cosim_version(), "run_id": run_id}
    attachments = {"scenario.yaml": scenario_text.encode(), "object.json": facts}
    sinks: list[Sink] = list(options.extra_sinks)
    try:
        if options.mcap:
            path = work_dir / "recording.mcap"
            sinks.insert(0, McapSink(path, metadata=meta, attachments=attachments))
        if options.rerun:
            # Rerun (its import, its encoding) in a process of its own, on another core
            rrd = RerunProcessSink(work_dir / "recording.rrd", recording_id=run_id)
            sinks.insert(int(options.mcap), rrd)
        sinks.extend(make(run_id) for make in options.sink_factories)
    except BaseException:
        FanOut(sinks).close()
        if beside is not None:
            beside.close()
        if pictures is not None:
            pictures.close()
        raise
    out = FanOut(sinks)
    result: dict[str, Any] = {
        "scenario": config.name,
        "kind": config.kind,
        "seed": config.seed,
        "version": cosim_version(),
        "status": "running",
    }
    try:
        out.announce_topics(run_topics(config, kind))  # live viewers announce them up front
        out.announce(meta, attachments)  # live streams carry the scenario too (bags keep it)
        data, history = _execute(config, kind, out, options, wanted, beside, pictures)
        result["verdict"] = verdict_of(data["solutions"])
        if problem is not None:  # what the numbers in `objectives` are, in SI units
            result["objectives"] = [
                {"name": o.name, "sense": o.sense, "unit": o.unit, "label": o.label or o.name}
                for o in problem.objectives
            ]
        result |= data
        out.end()  # every frame is written: the Rerun process finishes beside the pictures
        if pictures is not None:
            t = time.perf_counter()
            if not pictures.late(kind, data["solutions"], history, _progress(options)):
                from tools import plots  # a kind that does not pickle: drawn here

                jobs = plots.late_pictures(work_dir, kind, data["solutions"], history)
                for n, job in enumerate(jobs):
                    _progress(options)("plots", n, len(jobs))
                    interrupt.check("pictures")
                    job()
                pictures.wait()
                _progress(options)("plots", len(jobs), len(jobs))
            data["timing"]["plots_s"] = time.perf_counter() - t
        _progress(options)("record", 0, 1)
        out.close()  # in the try: a Ctrl-C while the recordings close still counts
        interrupt.check("closing the recordings")
        _progress(options)("record", 1, 1)
        result["status"] = "ok"
    except KeyboardInterrupt:
        result["status"] = "interrupted"
        out.hurry()
        raise
    except BaseException as exc:
        if interrupt.requested():  # whatever broke while stopping, the run was interrupted
            result["status"] = "interrupted"
            out.hurry()
            raise interrupt.Interrupted() from exc
        result["status"] = "failed"
        result["error"] = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        try:
            try:
                out.close()
            except Exception:
                if result["status"] != "interrupted":
                    raise  # an interrupted run's recordings closed as well as they could
            if beside is not None:
                beside.close()
            if pictures is not None:
                pictures.close()
        finally:
            _write_json(work_dir / "result.json", result)
            if result["status"] == "ok":
                os.replace(work_dir, final_dir)
                interrupt.discard()  # a Ctrl-C after this point came after the run
    return RunOutcome(run_dir=final_dir, result=result, kind=kind)


def run_topics(config: ScenarioBase, kind: Kind) -> dict[str, str]:
    """Every topic a run of `config` may write, with its schema: the run's own (the views, the
    optimisation's) and the kind's (`Kind.topics`), for live viewers to announce before the
    first frame. A topic may be announced and stay empty (no feasible exact front)."""
    topics = {"/views": "cosim.Views", "/verification": "cosim.Verification"}
    problem = kind.problem
    if problem is not None:
        topics |= {"/optim/generation": "cosim.Generation", "/optim/solutions": "cosim.Solutions"}
        if _exact_wanted(config, problem) == "yardstick":
            topics["/optim/quality"] = "cosim.Quality"
    return topics | kind.topics()


def _ga_seed(config: ScenarioBase) -> int:
    """`ga.seed` when given, else the scenario seed (which also makes terrains, objects)."""
    return config.seed if config.ga.seed is None else config.ga.seed


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)


def _objectives(problem: Problem, F: np.ndarray) -> dict[str, float]:
    return {o.name: float(v) for o, v in zip(problem.objectives, F, strict=True)}


def _generation_frame(problem: Problem, rep: GenerationReport) -> Frame:
    idx = unique_rows(rep.F[rep.feasible]) if rep.feasible.any() else np.array([], int)
    front = rep.F[rep.feasible][idx]
    best = {}
    for j, o in enumerate(problem.objectives):
        if len(front):
            col = front[:, j]
            best[o.name] = float(col.max() if o.sense == "max" else col.min())
    hv = None
    if problem.hv_reference is not None:
        hv = hypervolume(front, problem.objectives, problem.hv_reference)
    data = {
        "generation": rep.generation,
        "n_evals": rep.n_evals,
        "objectives": [o.name for o in problem.objectives],
        "senses": [o.sense for o in problem.objectives],
        "front": [[float(v) for v in row] for row in front],
        "best": best,
        "feasible": int(rep.feasible.sum()),
        "cv_min": rep.cv_min,
        "hypervolume": hv,
    }
    return Frame("/optim/generation", "cosim.Generation", rep.generation, data)


def _solutions_frame(stage: str, first: int, rows: list[dict[str, Any]], generation: int) -> Frame:
    """A stage's solutions, `first` the result.json index of the first (the one number every
    view names a solution by). A copy: sinks may encode it later (the Rerun writer batches),
    after the runner has appended to the list or added a solution's verification."""
    data = {"stage": stage, "first": first, "solutions": copy.deepcopy(rows)}
    return Frame("/optim/solutions", "cosim.Solutions", generation, data)


def _verification_frame(index: int, summary: dict[str, Any], t0: float, t1: float) -> Frame:
    """A simulated solution's outcome at the end of its simulation (`/verification`): viewers
    colour the solution by it (the solution lane, the Pareto points)."""
    passed = summary.get("passed")
    data = {
        "solution": index,
        "passed": passed if isinstance(passed, bool) else None,
        "reason": str(summary.get("reason") or ""),
        "t_start": t0,
        "t_end": t1,
    }
    return Frame("/verification", "cosim.Verification", seconds_to_ns(t1), data)


def _exact_wanted(config: ScenarioBase, problem: Problem) -> str | None:
    """ "optimiser" when the scenario asks for the exact set instead of the GA, "yardstick"
    when it measures the GA's front against it (`ga.front_quality`, and it fits), else None."""
    if choose_optimiser(problem, config.ga.optimiser, config.ga.exact_limit) == "exact":
        return "optimiser"
    count = subset_count(problem)
    if config.ga.front_quality and count is not None and count <= config.ga.exact_limit:
        return "yardstick"
    return None


def _exact_here(
    config: ScenarioBase, problem: Problem, progress: Progress, timing: dict[str, float]
) -> GAResult:
    """The exact set, enumerated in this process (progress and Ctrl-C per chunk)."""
    t = time.perf_counter()

    def on_progress(done: int, total: int) -> None:
        interrupt.check("exact enumeration")
        progress("exact", done, total)

    exact = solve_exact(problem, limit=config.ga.exact_limit, on_progress=on_progress)
    timing["exact_s"] = time.perf_counter() - t
    timing["exact_evals"] = exact.n_evals
    return exact


def _quality_frames(
    problem: Problem, exact: GAResult, history: list[dict[str, Any]]
) -> list[Frame]:
    """Per generation, the share of the exact front's hypervolume the GA's front reached (a
    `/optim/quality` frame each, on the generation timeline)."""
    ideal, span = normaliser(exact.F[exact.feasible], problem.objectives)
    hv_exact = normalised_hv(exact.F[exact.feasible], problem.objectives, ideal, span)

    def ratio(front: np.ndarray) -> float:
        return normalised_hv(front, problem.objectives, ideal, span) / hv_exact

    frames = []
    for h in history:
        front = np.asarray(h["front"], float).reshape(-1, len(problem.objectives))
        data = {"generation": h["generation"], "hv_ratio": ratio(front)}
        frames.append(Frame("/optim/quality", "cosim.Quality", h["generation"], data))
    return frames


def _exact_solutions(problem: Problem, exact: GAResult) -> list[dict[str, Any]]:
    """The exact Pareto set as solutions of stage "exact" (one per objective vector)."""
    rows = []
    for i in unique_rows(exact.F):
        if exact.feasible[i]:
            sol = {
                "objectives": _objectives(problem, exact.F[i]),
                "feasible": True,
                "stage": "exact",
            }
            rows.append(sol | problem.decode(exact.X[i]))
    return rows


def _optimise(
    config: ScenarioBase,
    problem: Problem,
    exact: GAResult | None,
    on_generation: Callable[[GenerationReport], None],
    out: FanOut,
    progress: Progress,
    timing: dict[str, float],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[int], np.ndarray]:
    """The GA, the exact set (`ga.optimiser`) or the kind's warm start (`Problem.warm_start`),
    then the IPOPT refinement of a spread of its feasible front (solutions in place)."""
    stage = choose_optimiser(problem, config.ga.optimiser, config.ga.exact_limit)
    t = time.perf_counter()
    seeds = problem.warm_start()
    if seeds is not None:  # the kind trusts these: no GA, refined as the GA's best would be
        ga = evaluate_seeds(problem, seeds)
        stage = "warm"
        # the seeds as generation 0: the recording and the convergence picture show them
        cv = np.maximum(ga.G, 0).sum(axis=1) if ga.G.size else np.zeros(len(ga.X))
        report = GenerationReport(0, ga.n_evals, ga.X, ga.F, ga.feasible, float(cv.min()))
        on_generation(report, False)
        progress("warm start", 1, 1)  # no GA bar that never fills
        timing["ga_s"] = time.perf_counter() - t
        timing["ga_evals"] = ga.n_evals
    elif stage == "exact":
        ga = exact
        assert ga is not None
    else:
        progress("ga", 0, config.ga.generations)
        ga = run_ga(
            problem,
            population=config.ga.population,
            generations=config.ga.generations,
            seed=_ga_seed(config),
            on_generation=on_generation,
        )
        timing["ga_s"] = time.perf_counter() - t
        timing["ga_evals"] = ga.n_evals
    last_gen = ga.generations

    keep = unique_rows(ga.F)
    solutions: list[dict[str, Any]] = []
    for i in keep:
        sol = {
            "objectives": _objectives(problem, ga.F[i]),
            "feasible": bool(ga.feasible[i]),
            "stage": stage,
        }
        sol |= problem.decode(ga.X[i])
        solutions.append(sol)
    feasible_idx = [j for j, s in enumerate(solutions) if s["feasible"]]
    F_keep = ga.F[keep]
    out.write(_solutions_frame(stage, 0, solutions, last_gen))

    # refine a spread of the feasible front; with none feasible, the least violating GA
    # solution (the GA's best, first in its order): IPOPT may restore feasibility
    t = time.perf_counter()
    if feasible_idx:
        picks = [
            feasible_idx[j]
            for j in spread(F_keep[feasible_idx], problem.objectives, config.refine.solutions)
        ]
    else:
        picks = [0][: config.refine.solutions] if solutions else []
    refined: list[dict[str, Any]] = []
    if picks:
        progress("refine", 0, len(picks))
    for n, j in enumerate(picks):
        interrupt.check("refinement")
        with reporting(progress):  # the kind's NLP building and IPOPT's iterations
            nlp = problem.refinement(ga.X[keep[j]])
            if nlp is None:
                continue
            r = refine_stages(nlp, problem.objectives, max_iter=config.refine.max_iter)
        solver: dict[str, Any] = {"status": r.status, "iterations": r.iterations, "step": r.step}
        if r.stages:
            solver["stages"] = list(r.stages)
        sol = {
            "objectives": _objectives(problem, r.F),
            "feasible": r.feasible,
            "stage": "refined",
            "seed_solution": j,
            "improved": r.improved,
            "solver": solver,
        }
        sol |= r.decoded
        refined.append(sol)
        interrupt.check("refinement")  # IPOPT runs to its end: the flag is seen after it
        progress("refine", n + 1, len(picks))
    timing["refine_s"] = time.perf_counter() - t
    if refined:
        out.write(_solutions_frame("refined", len(solutions), refined, last_gen))
    solutions.extend(refined)
    return solutions, refined, feasible_idx, F_keep


def _single_objective(
    config: ScenarioBase,
    problem: Problem | None,
    out: FanOut,
    progress: Progress,
    timing: dict[str, float],
    first: int,
) -> list[dict[str, Any]]:
    """With `ga.single_objective`, each objective optimised alone (same budget and seed): the
    best of each as a solution of stage "single" naming the objective it was run for, with all
    objectives evaluated (the lecture's table)."""
    if problem is None or not config.ga.single_objective or len(problem.objectives) < 2:
        return []
    t = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for n, objective in enumerate(problem.objectives):
        ga = run_ga(
            SingleObjective(problem, n),
            population=config.ga.population,
            generations=config.ga.generations,
            seed=_ga_seed(config),
            on_generation=lambda rep: interrupt.check("single-objective GA"),
        )
        x = ga.X[0]
        ev = problem.evaluate(x[None])
        sol = {
            "objectives": _objectives(problem, ev.F[0]),
            "feasible": bool(ev.feasible[0]),
            "stage": "single",
            "optimised": objective.name,
        }
        rows.append(sol | problem.decode(x))
        progress("single", n + 1, len(problem.objectives))
    timing["single_s"] = time.perf_counter() - t
    out.write(_solutions_frame("single", first, rows, config.ga.generations))
    return rows


def _chosen(
    config: ScenarioBase,
    problem: Problem | None,
    solutions: list[dict[str, Any]],
    refined: list[dict[str, Any]],
    feasible_idx: list[int],
    F_keep: np.ndarray,
) -> list[int]:
    """The solutions to simulate: the refined ones, else a spread of the feasible front, else
    the least violating one (it shows why); at most `verify.solutions`."""
    base = len(solutions) - len(refined)
    chosen = list(range(base, len(solutions)))
    if not chosen and feasible_idx and problem is not None:
        chosen = [
            feasible_idx[j]
            for j in spread(F_keep[feasible_idx], problem.objectives, config.verify.solutions)
        ]
    elif not chosen and solutions:
        chosen = [0]  # nothing feasible: the least violating solution shows why
    return chosen[: config.verify.solutions]


def first_solution(config: ScenarioBase, kind: Kind) -> dict[str, Any]:
    """The solution a run of `config` simulates first, without recording or simulating
    anything (the GA and refinement only; the yardstick's exact set is left out unless it is
    the optimiser): what `tools.gym` starts its episodes from."""
    problem = kind.problem
    if problem is None:
        return {"objectives": {}, "feasible": True, "stage": "given"}
    timing: dict[str, float] = {}
    progress = _progress(RunOptions())
    wanted = _exact_wanted(config, problem)
    exact = _exact_here(config, problem, progress, timing) if wanted == "optimiser" else None
    with interrupt.deferred():
        solutions, refined, feasible_idx, F_keep = _optimise(
            config, problem, exact, lambda rep, ga=True: None, FanOut([]), progress, timing
        )
    chosen = _chosen(config, problem, solutions, refined, feasible_idx, F_keep)
    if not chosen:
        raise ValueError(f"scenario {config.name!r}: the optimisation gave no solution")
    return solutions[chosen[0]]


def _execute(
    config: ScenarioBase,
    kind: Kind,
    out: FanOut,
    options: RunOptions,
    wanted: str | None,
    beside: ExactBeside | None,
    pictures: PicturesBeside | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """Everything that writes frames: the optimisation, the yardstick, the simulations.
    Gives result.json's entries and the per-generation history (for the pictures)."""
    progress = _progress(options)
    timing: dict[str, float] = {}
    problem = kind.problem
    out.write(Frame("/views", "cosim.Views", 0, kind.views().to_json()))
    for frame in kind.static_frames():
        out.write(frame)

    history: list[dict[str, Any]] = []
    exact = _exact_here(config, problem, progress, timing) if wanted == "optimiser" else None

    def on_generation(rep: GenerationReport, ga: bool = True) -> None:
        frame = _generation_frame(problem, rep)
        history.append(frame.data)
        out.write(frame)
        interrupt.check("GA")
        if ga:  # a warm start's seeds are generation 0 too, but no GA runs
            progress("ga", rep.generation, config.ga.generations)

    solutions: list[dict[str, Any]] = []
    refined: list[dict[str, Any]] = []
    feasible_idx: list[int] = []
    F_keep = np.zeros((0, 0))
    extra: dict[str, Any] = {}
    yardstick: list[dict[str, Any]] = []
    if problem is None:
        # nothing to optimise (the kind has no problem): one given solution is simulated
        solutions.append({"objectives": {}, "feasible": True, "stage": "given"})
    else:
        try:
            solutions, refined, feasible_idx, F_keep = _optimise(
                config, problem, exact, on_generation, out, progress, timing
            )
            if beside is not None and solutions and solutions[0]["stage"] == "ga":
                exact = beside.result(timing)
        finally:
            if beside is not None:
                beside.close()
        if beside is not None and exact is not None:
            # the GA's front against the exact one, and the exact set beside the GA's
            if exact.feasible.any():
                for frame in _quality_frames(problem, exact, history):
                    out.write(frame)
                ga_front = F_keep[feasible_idx]
                fq = front_quality(ga_front, exact.F[exact.feasible], problem.objectives)
                extra["front_quality"] = fq.as_dict()
            yardstick = _exact_solutions(problem, exact)
    singles = _single_objective(config, problem, out, progress, timing, len(solutions))
    if yardstick:  # after the singles in result.json
        first = len(solutions) + len(singles)
        out.write(_solutions_frame("exact", first, yardstick, config.ga.generations))
    if pictures is not None and problem is not None:
        pictures.early(problem.objectives, history)  # drawn while the solutions are simulated

    # simulate the chosen solutions in Exudyn: the refined ones, else a spread of the front
    t = time.perf_counter()
    chosen = _chosen(config, problem, solutions, refined, feasible_idx, F_keep)
    t0 = 0.0
    if chosen:
        progress(kind.simulate_label, 0, len(chosen))
    for n, j in enumerate(chosen):
        interrupt.check(kind.simulate_label)
        sim = kind.simulate(solutions[j], j, t0, out.write, options.controller)
        for frame in sim.frames:
            out.write(frame)
        solutions[j]["verification"] = sim.summary | {"t_start": t0}
        out.write(_verification_frame(j, sim.summary, t0, t0 + sim.duration))
        t0 += sim.duration + 0.1
        interrupt.check(kind.simulate_label)
        progress(kind.simulate_label, n + 1, len(chosen))
    timing["verify_s"] = time.perf_counter() - t
    solutions.extend(singles + yardstick)
    for s in solutions:
        s.setdefault("verification", None)
    return kind.describe() | extra | {"solutions": solutions, "timing": timing}, history
