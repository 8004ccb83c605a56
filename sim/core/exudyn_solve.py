"""`mbs.SolveDynamic` with a Python pre-step function that can neither crash the solver nor
turn Ctrl-C into a solver failure.

Exudyn calls the pre-step function from C++. An exception escaping it (a bug in the control
code, or KeyboardInterrupt) becomes "DYNAMIC SOLVER FAILED" and a `ModelError` or a
`SystemError` carrying Exudyn's stack, not the exception itself. Here the function runs
inside a `try` that keeps the exception and returns False, which stops the solver cleanly;
the exception is re-raised once `SolveDynamic` has returned. Ctrl-C is deferred for the whole
solve (`sim.core.interrupt`) and checked before every step, so an interrupted simulation
ends in KeyboardInterrupt after the solver stopped, wherever the signal landed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sim.core import interrupt

PreStep = Callable[[Any, float], bool]


def solve_dynamic(mbs: Any, settings: Any, solver_type: Any, pre_step: PreStep | None) -> bool:
    """Integrate `mbs` with `settings` and `solver_type` (an `exu.DynamicSolverType`), calling
    `pre_step(mbs, t_end)` before each step (return False to stop). Returns the solver's
    success flag; raises what `pre_step` raised, or `interrupt.Interrupted` after Ctrl-C."""
    failure: list[BaseException] = []

    def guarded(mbs_: Any, t: float) -> bool:
        if interrupt.requested():
            return False
        if pre_step is None:
            return True
        try:
            return bool(pre_step(mbs_, t))
        except BaseException as exc:  # kept and raised after the solver has stopped
            failure.append(exc)
            return False

    with interrupt.deferred():
        mbs.SetPreStepUserFunction(guarded)
        try:
            ok = bool(mbs.SolveDynamic(settings, solverType=solver_type))
        except BaseException as exc:
            # an exception while a stop was requested is the stop (e.g. Exudyn's own
            # complaint about a step that was cut short)
            if interrupt.requested() or isinstance(exc, KeyboardInterrupt):
                raise interrupt.Interrupted("simulation") from exc
            raise
        if failure:
            raise failure[0]
        interrupt.check("simulation")
    return ok
