"""Gradient-based refinement of GA solutions with CasADi/IPOPT.

Each GA seed is refined by an epsilon-constraint scalarisation: minimise the normalised sum of
objectives while no objective may get worse than the seed's. The optimum is then re-judged
with the Problem's own (exact, non-smooth) evaluation; if the smooth model over-promised, a
backtracking line search towards the seed finds the longest step that still dominates or
equals it. So a refined solution never loses to its seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from optim.select import as_min
from sim.core import interrupt
from sim.core.problem import NLP, Objective


@dataclass(frozen=True)
class Refined:
    w: np.ndarray
    F: np.ndarray
    G: np.ndarray
    feasible: bool
    decoded: dict[str, Any]
    improved: bool
    status: str
    iterations: int
    step: float
    #: per stage of a staged NLP (`NLP.then`): status, iterations, step; empty for one stage
    stages: tuple[dict[str, Any], ...] = ()


def refine_stages(nlp: NLP, objectives: Sequence[Objective], max_iter: int = 200) -> Refined:
    """Refine, then each further stage the NLP asks for (`nlp.then`), each from the point the
    stage before accepted, so the result is never worse than the first seed. Iterations add
    up; status and step are the last stage's."""
    r = refine(nlp, objectives, max_iter=max_iter)
    done = [r]
    while nlp.then is not None:
        nxt = nlp.then(r.w, r.feasible)
        if nxt is None:
            break
        nlp = nxt
        r = refine(nlp, objectives, max_iter=max_iter)
        done.append(r)
    if len(done) == 1:
        return r
    return replace(
        r,
        improved=any(d.improved for d in done),
        iterations=sum(d.iterations for d in done),
        stages=tuple(
            {"status": d.status, "iterations": d.iterations, "step": d.step} for d in done
        ),
    )


def dominates_or_equals(
    a: np.ndarray, b: np.ndarray, objectives: Sequence[Objective], rtol: float = 1e-9
) -> bool:
    """True when objective vector a is nowhere worse than b (natural senses)."""
    am, bm = as_min(a, objectives), as_min(b, objectives)
    return bool(np.all(am <= bm + rtol * np.maximum(1.0, np.abs(bm))))


def refine(nlp: NLP, objectives: Sequence[Objective], max_iter: int = 200) -> Refined:
    """Refine one solution; returns the accepted point (possibly the seed itself).

    `nlp.info["ipopt"]` (optional) holds IPOPT options of the kind's own that override the
    defaults here (e.g. a limited-memory Hessian for a costly model)."""
    import casadi as ca  # here, so that importing optim (GA, exact) does not load CasADi

    from sim.core import progress

    sign = [(-1.0 if o.sense == "max" else 1.0) for o in objectives]
    no_worse = ca.vertcat(*[s * o for s, o in zip(sign, nlp.objectives, strict=True)])
    # bounds from the smooth model's own values at the seed (it may use stand-ins), tightened
    # by a hair so that solver tolerances cannot turn "no worse" into "slightly worse"
    smooth_seed = np.asarray(ca.Function("o", [nlp.w], [no_worse])(nlp.w0), float).ravel()
    scale = np.maximum(np.abs(smooth_seed), 1e-6)
    f = sum(o / sc for o, sc in zip(ca.vertsplit(no_worse), scale, strict=True))
    g = ca.vertcat(nlp.g, no_worse)
    lbg = np.concatenate([nlp.lbg, np.full(len(objectives), -np.inf)])
    ubg = np.concatenate([nlp.ubg, smooth_seed - 1e-7 * scale])
    if not bool(nlp.exact(nlp.w0[None]).feasible[0]):
        # an infeasible seed (a warm start, a GA without a feasible solution) gives way to
        # any feasible point (see below): "no worse" would forbid the feasible optimum when
        # it costs more than the infeasible seed, and leave IPOPT an empty set
        ubg[len(nlp.ubg) :] = np.inf
    stop = _stop_when_interrupted(nlp.w.numel(), g.numel(), max_iter)
    solver = ca.nlpsol(
        "refine",
        "ipopt",
        {"x": nlp.w, "f": f, "g": g},
        {
            "print_time": False,
            "iteration_callback": stop,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "max_iter": max_iter,
                "tol": 1e-10,
                **nlp.info.get("ipopt", {}),
            },
        },
    )
    sol = solver(x0=nlp.w0, lbx=nlp.lbw, ubx=nlp.ubw, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    if max_iter:  # the stage ends where IPOPT stopped: converged, it took fewer iterations
        n_iter = int(stats.get("iter_count", 0))
        progress.report("ipopt", n_iter, n_iter)
    w_opt = np.asarray(sol["x"], dtype=float).ravel()

    steps = [1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125]
    candidates = np.array([nlp.w0 + t * (w_opt - nlp.w0) for t in steps] + [nlp.w0])
    ev = nlp.exact(candidates)
    seed_ev = ev.F[-1]
    for i, t in enumerate([*steps, 0.0]):
        # a feasible seed only gives way to feasible points that are nowhere worse; an
        # infeasible one to any feasible point (feasibility first), or to one nowhere worse
        better = dominates_or_equals(ev.F[i], seed_ev, objectives)
        feasible = bool(ev.feasible[i])
        if (feasible and better) if ev.feasible[-1] else (feasible or better):
            w = candidates[i]
            return Refined(
                w=w,
                F=ev.F[i],
                G=ev.G[i],
                feasible=bool(ev.feasible[i]),
                decoded=nlp.decode(w),
                improved=t > 0 and not np.allclose(ev.F[i], seed_ev, rtol=1e-12, atol=0),
                status=str(stats.get("return_status", "")),
                iterations=int(stats.get("iter_count", 0)),
                step=t,
            )
    raise AssertionError("the seed always dominates-or-equals itself")  # pragma: no cover


def _stop_when_interrupted(nx: int, ng: int, max_iter: int = 0) -> Any:
    """An IPOPT iteration callback that stops the solve once Ctrl-C was asked for
    (`sim.core.interrupt`): IPOPT is C++ and runs to its end otherwise (tens of seconds for
    a rover path or a walk's steps), while the signal handler waits for Python code to run.
    Calling back into Python each iteration also lets that handler run, and reports the
    iterations as the "ipopt" stage (`sim.core.progress`), so a long solve shows movement."""
    import casadi as ca

    from sim.core import progress

    class Stop(ca.Callback):
        def __init__(self) -> None:
            ca.Callback.__init__(self)
            self.iterations = -1  # IPOPT calls back at iteration 0 (the seed) too
            self.construct("stop_when_interrupted", {})

        def get_n_in(self) -> int:
            return ca.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return ca.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "stop"

        def get_sparsity_in(self, i: int):
            size = {"f": 1, "x": nx, "lam_x": nx, "g": ng, "lam_g": ng}.get(ca.nlpsol_out(i))
            return ca.Sparsity(0, 0) if size is None else ca.Sparsity.dense(size)

        def eval(self, arg):
            self.iterations += 1
            if max_iter:
                progress.report("ipopt", min(self.iterations, max_iter), max_iter)
            return [1 if interrupt.requested() else 0]

    return Stop()
