"""Each objective of a multi-objective Problem optimised alone (the lecture's table of
single-objective runs beside the NSGA-II front)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.core.problem import NLP, Evaluation, Problem


class SingleObjective(Problem):
    """A view of `problem` with objective `j` alone: same decisions, constraints and decoding."""

    def __init__(self, problem: Problem, j: int) -> None:
        self.inner = problem
        self.j = j
        self.objectives = (problem.objectives[j],)
        self.constraints = problem.constraints
        self.n_var = problem.n_var
        self.k_ones = problem.k_ones
        self.ones_range = problem.ones_range
        self.xl = problem.xl
        self.xu = problem.xu
        self.hv_reference = None

    def evaluate(self, X: np.ndarray) -> Evaluation:
        ev = self.inner.evaluate(X)
        return Evaluation(F=ev.F[:, [self.j]], G=ev.G)

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        return self.inner.decode(x)

    def refinement(self, x: np.ndarray) -> NLP | None:
        return None
