"""Building the CasADi refinement NLPs of the kinds: variables and constraints added in order,
and the closure block the grasp and swarm refinements share.

Imported only when a refinement is built (it brings CasADi).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from sim.core.closure import positive_null_vector
from sim.core.problem import NLP, Evaluation

#: upper bound of a closure multiplier (they start from an LP solution clipped to it)
MAX_MULTIPLIER = 1e3


class NLPBuilder:
    """Collects decision variables (symbol, start, bounds) and constraints (expression, bounds)
    in the order they are added, then makes the `NLP`."""

    def __init__(self) -> None:
        self._w: list[Any] = []
        self._w0: list[np.ndarray] = []
        self._lbw: list[np.ndarray] = []
        self._ubw: list[np.ndarray] = []
        self._g: list[Any] = []
        self._lbg: list[float] = []
        self._ubg: list[float] = []

    def variables(self, sym: Any, start: Any, lower: Any, upper: Any) -> Any:
        """Add a vector of decision variables; returns the symbol."""
        n = sym.shape[0]
        self._w.append(sym)
        self._w0.append(np.broadcast_to(np.asarray(start, float), (n,)))
        self._lbw.append(np.broadcast_to(np.asarray(lower, float), (n,)))
        self._ubw.append(np.broadcast_to(np.asarray(upper, float), (n,)))
        return sym

    def constrain(
        self, expr: Any, lower: float | Sequence[float], upper: float | Sequence[float]
    ) -> None:
        """lower <= expr <= upper (scalars broadcast over a vector expression)."""
        n = expr.shape[0] if hasattr(expr, "shape") else 1
        self._g.append(expr)
        self._lbg += list(np.broadcast_to(np.asarray(lower, float), (n,)))
        self._ubg += list(np.broadcast_to(np.asarray(upper, float), (n,)))

    def closure(self, W: Any, w_sym: Any, w_start: np.ndarray) -> bool:
        """Keep the contact wrenches W (3, m; columns are unit-force wrenches) in closure:
        strictly positive multipliers lam >= 1 with W lam = 0, and W full rank (its Gram
        determinant at least half its start value). Starts lam from an LP; returns False (and
        adds nothing) when W is not in closure at the start."""
        W0 = np.asarray(ca.Function("W", [w_sym], [W])(w_start))
        lam0 = positive_null_vector(W0)
        if lam0 is None:
            return False
        lam = ca.SX.sym("lam", W.shape[1])
        self.variables(lam, lam0, 1.0, MAX_MULTIPLIER)
        self.constrain(W @ lam, 0.0, 0.0)
        self.constrain(ca.det(W @ W.T), 0.5 * float(np.linalg.det(W0 @ W0.T)), np.inf)
        return True

    def build(
        self,
        objectives: list[Any],
        exact: Callable[[np.ndarray], Evaluation],
        decode: Callable[[np.ndarray], dict[str, Any]],
    ) -> NLP:
        return NLP(
            w=ca.vertcat(*self._w),
            w0=np.concatenate(self._w0).astype(float),
            lbw=np.concatenate(self._lbw).astype(float),
            ubw=np.concatenate(self._ubw).astype(float),
            objectives=objectives,
            g=ca.vertcat(*self._g),
            lbg=np.asarray(self._lbg, float),
            ubg=np.asarray(self._ubg, float),
            exact=exact,
            decode=decode,
        )
