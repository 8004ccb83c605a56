"""The optimisation interface a scenario kind exposes; `optim/` works on this alone.

A Problem evaluates a whole population at once (vectorised, pymoo style). Objectives are
reported in their natural units and senses (`maximise` flags which to maximise); constraint
values G are feasible where G <= 0.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np


@dataclass(frozen=True)
class Objective:
    """One objective: its name in result.json, whether it is minimised or maximised, its SI
    unit ("rad" objectives are shown in degrees in tables and pictures) and a label for axes."""

    name: str
    sense: Literal["min", "max"]
    unit: str = ""
    label: str = ""


@dataclass(frozen=True)
class Evaluation:
    """F (pop, n_obj) natural units; G (pop, n_constr), feasible where all G <= 0."""

    F: np.ndarray
    G: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return np.all(self.G <= 0, axis=1) if self.G.size else np.ones(len(self.F), bool)


class Problem(ABC):
    """Decision variables are either a bit string with exactly `k_ones` ones (vtype bool), a bit
    string whose number of ones lies in `ones_range` (inclusive; vtype bool), or real vectors
    within [xl, xu]."""

    objectives: tuple[Objective, ...]
    constraints: tuple[str, ...]
    n_var: int
    k_ones: int | None = None
    ones_range: tuple[int, int] | None = None
    xl: np.ndarray | None = None
    xu: np.ndarray | None = None
    hv_reference: np.ndarray | None = None  # minimisation-form point every sane solution beats

    @abstractmethod
    def evaluate(self, X: np.ndarray) -> Evaluation:
        """Objectives and constraints of a population X (pop, n_var)."""

    @abstractmethod
    def decode(self, x: np.ndarray) -> dict[str, Any]:
        """The kind's JSON description of one solution (e.g. grasp contacts)."""

    def refinement(self, x: np.ndarray) -> NLP | None:
        """A CasADi formulation seeded at GA solution x, or None if the kind has none."""
        return None

    def warm_start(self) -> np.ndarray | None:
        """Decisions (k, n_var) the kind already trusts (a learned model's prediction, a
        stored optimum), or None (the default): the GA searches.

        When a kind gives them, the runner runs no GA: it evaluates these rows with
        `evaluate`, keeps them as solutions of stage "warm" (in the GA's order: feasible
        first, then by the first objective) and refines them with `refinement` exactly as it
        would the GA's best. So a warm start costs k evaluations and the refinement, and a
        config chooses it (e.g. the biped's `gait.warm_start`), not the runner."""
        return None


@dataclass
class NLP:
    """A smooth continuous problem around one GA solution, for gradient-based refinement.

    `w` is a CasADi symbol vector with start `w0` and bounds; `objectives` are CasADi
    expressions in the Problem's objective order and senses; `g` with bounds are the smooth
    constraints. `exact(W)` evaluates candidate vectors W (m, n_w) with the Problem's own,
    non-smooth code, and `decode(w)` describes one, so refined and GA solutions are judged alike.
    `info` carries facts about the NLP; its "ipopt" entry, if any, overrides IPOPT options.
    `then` chains stages: each is refined from the point the one before accepted.
    """

    w: Any
    w0: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    objectives: list[Any]
    g: Any
    lbg: np.ndarray
    ubg: np.ndarray
    exact: Callable[[np.ndarray], Evaluation]
    decode: Callable[[np.ndarray], dict[str, Any]]
    info: dict[str, Any] = field(default_factory=dict)
    #: a further stage (e.g. the constraints sampled densely): given the point this stage
    #: accepted and whether it is feasible, the NLP to refine it with next, or None
    then: Callable[[np.ndarray, bool], NLP | None] | None = None
