"""The biped kind's step optimisation as one call: GA over P (or a given warm start), then IPOPT
from the best, re-judged with the exact code. Callable as a function of (config, optional
warm start P), as the gait dataset's sweeps and its learned warm starts need."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from optim.ga import GenerationReport, run_ga
from optim.refine import refine_stages
from sim.kinds.biped.config import BipedConfig
from sim.kinds.biped.problem import BipedProblem
from sim.kinds.biped.refine import parameters


@dataclass
class StepSolution:
    """The optimised step: P, its work W (J), feasibility, the GA seed it came from and the
    decoded description (see `BipedProblem.decode`)."""

    P: np.ndarray
    work: float
    feasible: bool
    seed_P: np.ndarray
    seed_work: float
    seed_feasible: bool
    refined: bool
    decoded: dict[str, Any]
    timing: dict[str, float] = field(default_factory=dict)
    ipopt: dict[str, Any] = field(default_factory=dict)


def optimise_step(
    config: BipedConfig,
    warm_start: np.ndarray | None = None,
    *,
    problem: BipedProblem | None = None,
    on_generation: Callable[[GenerationReport], None] | None = None,
) -> StepSolution:
    """GA (config.ga, seed config.seed) then IPOPT (config.refine.max_iter); with a warm start
    P (given, or the learned model's of `gait.warm_start`) the GA is skipped and IPOPT starts
    from it."""
    problem = problem or BipedProblem(config)
    if warm_start is None:  # the config's own (gait.warm_start), if any
        warm_start = problem.warm_start()
    timing: dict[str, float] = {}
    t0, c0 = time.perf_counter(), time.process_time()
    if warm_start is None:
        res = run_ga(
            problem,
            population=config.ga.population,
            generations=config.ga.generations,
            seed=config.seed,
            on_generation=on_generation,
        )
        seed = np.asarray(res.X[0], float)
        seed_work, seed_feasible = float(res.F[0, 0]), bool(res.feasible[0])
    else:
        seed = np.clip(np.asarray(warm_start, float).ravel(), problem.xl, problem.xu)
        ev = problem.evaluate(seed[None])
        seed_work, seed_feasible = float(ev.F[0, 0]), bool(ev.feasible[0])
    timing["ga_s"] = time.perf_counter() - t0
    P, work, feasible, refined, info = seed, seed_work, seed_feasible, False, {}
    if config.refine.solutions > 0 and config.refine.max_iter > 0:
        # IPOPT on the GA's samples, then the dense stage where the constraints need it
        # (`BipedProblem.refinement`); every stage never worse than its seed
        t1 = time.perf_counter()
        r = refine_stages(problem.refinement(seed), problem.objectives, config.refine.max_iter)
        P = parameters(problem, r.w)
        work, feasible, refined = float(r.F[0]), bool(r.feasible), bool(r.improved)
        stages = list(r.stages) or [{"status": r.status, "iterations": r.iterations}]
        info = {"iterations": r.iterations, "stages": stages}
        timing["refine_s"] = time.perf_counter() - t1
    timing["total_s"] = time.perf_counter() - t0
    timing["cpu_s"] = time.process_time() - c0  # this process only: less hit by other load
    return StepSolution(
        P=P,
        work=work,
        feasible=feasible,
        seed_P=seed,
        seed_work=seed_work,
        seed_feasible=seed_feasible,
        refined=refined,
        decoded=problem.decode(P),
        timing=timing,
        ipopt=info,
    )
