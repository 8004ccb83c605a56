"""The rover's GA problem: tune the potential field's weights w = (w1, w2, w3, w4).

Each candidate's path is integrated by the field (all candidates together, `field.rollout`),
then judged on the quasi-static model (`objectives`). Constraints, feasible where <= 0:

- arrival: distance left to the goal, m (0 once the path arrived);
- clearance: `rover.clearance` minus the least gap between the rover's reach and a rock, m;
- slope: the steepest chassis tilt along the path minus `rover.max_slope`, rad.

`RoverProblem(config, objectives=["f3"])` (or `problem.single("f3")`) is a single-objective
variant on the same terrain: the lecture's table is four of those, its front the full one.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sim.core.problem import NLP, Evaluation, Objective, Problem
from sim.kinds.rover.config import OBJECTIVE_NAMES, RoverConfig
from sim.kinds.rover.field import ARRIVED, REASONS, PotentialField, Rollout
from sim.kinds.rover.objectives import UNITS, PathEvaluator, PathMetrics
from sim.kinds.rover.terrain import Terrain, build_terrain

CONSTRAINTS = ("arrival", "clearance", "slope")
#: what f1..f4 are, for axes and tables: f1 and f2 are ratios integrated along the path (so m)
LABELS = {
    "f1": "f1 wheel-speed ratio × path",
    "f2": "f2 traction/normal × path",
    "f3": "f3 motor energy",
    "f4": "f4 path length",
}
WEIGHT_NAMES = ("w1", "w2", "w3", "w4")


class RoverProblem(Problem):
    """Potential-field weights in [weights.lower, weights.upper], objectives from the YAML
    (or the ones given)."""

    constraints = CONSTRAINTS
    n_var = 4

    def __init__(
        self,
        config: RoverConfig,
        terrain: Terrain | None = None,
        objectives: Sequence[str] | None = None,
    ):
        self.config = config
        self.terrain = terrain if terrain is not None else build_terrain(config)
        self.reach = config.rover.footprint_radius
        self.field = PotentialField(
            self.terrain, config.planner, config.start, config.goal, self.reach
        )
        self.evaluator = PathEvaluator(self.terrain, config)
        self.names = tuple(objectives or config.objectives)
        unknown = set(self.names) - set(OBJECTIVE_NAMES)
        if unknown:
            raise ValueError(f"unknown objectives {sorted(unknown)}")
        self.columns = [OBJECTIVE_NAMES.index(n) for n in self.names]
        self.objectives = tuple(Objective(n, "min", UNITS[n], LABELS[n]) for n in self.names)
        self.xl = np.asarray(config.weights.lower, float)
        self.xu = np.asarray(config.weights.upper, float)

    def single(self, name: str) -> RoverProblem:
        """The same problem with objective `name` alone (shares the terrain)."""
        return RoverProblem(self.config, self.terrain, [name])

    # -- exact, vectorised -------------------------------------------------------------
    def evaluate(self, X: np.ndarray) -> Evaluation:
        ro, m = self.judge(X)
        return Evaluation(F=m.F[:, self.columns], G=self.violations(ro.final_distance, m, ro))

    def judge(self, X: np.ndarray) -> tuple[Rollout, PathMetrics]:
        """The rollouts of weight vectors X (P, 4) and their metrics."""
        ro = self.field.rollout(np.asarray(X, float))
        return ro, self.evaluator.evaluate(ro.paths, ro.n_points)

    def violations(
        self, remaining: np.ndarray, m: PathMetrics, ro: Rollout | None = None
    ) -> np.ndarray:
        """Constraint values (P, 3) from the distance left to the goal and the metrics."""
        arrival = np.asarray(remaining, float)
        if ro is not None:
            arrival = np.where(ro.status == ARRIVED, 0.0, np.maximum(arrival, 1e-6))
        cfg = self.config.rover
        return np.column_stack([arrival, cfg.clearance - m.min_gap, m.max_tilt - cfg.max_slope])

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        x = np.asarray(x, float)
        ro, m = self.judge(x[None])
        G = self.violations(ro.final_distance, m, ro)[0]
        out = {"weights": {n: float(v) for n, v in zip(WEIGHT_NAMES, x, strict=True)}}
        out |= {"planner": {"status": REASONS[int(ro.status[0])], "arrived": bool(ro.arrived[0])}}
        out |= self.describe_path(ro.path(0), m, G)
        return out

    def describe_path(self, path: np.ndarray, m: PathMetrics, G: np.ndarray) -> dict[str, Any]:
        """JSON of one path: polyline with z, all four objectives, the constraint values and
        what makes it infeasible (empty when feasible)."""
        z = self.evaluator.height(path)[:, 0]
        why = []
        if G[0] > 0:
            why.append(f"does not reach the goal ({G[0]:.2f} m short)")
        if G[1] > 0:
            need = self.config.rover.clearance
            why.append(f"comes within {m.min_gap[0]:.2f} m of a rock (needs {need:g})")
        if G[2] > 0:
            why.append(
                f"tilts {np.degrees(m.max_tilt[0]):.1f} deg "
                f"(limit {np.degrees(self.config.rover.max_slope):.1f})"
            )
        return {
            "path": [[float(a), float(b), float(c)] for (a, b), c in zip(path, z, strict=True)],
            "all_objectives": {n: float(v) for n, v in zip(OBJECTIVE_NAMES, m.F[0], strict=True)},
            "constraints": {n: float(v) for n, v in zip(CONSTRAINTS, G, strict=True)},
            "max_tilt": float(m.max_tilt[0]),
            "min_gap": float(m.min_gap[0]),
            "infeasible_because": why,
        }

    def refinement(self, x: np.ndarray) -> NLP | None:
        from sim.kinds.rover.refine import path_nlp  # CasADi only when refining

        return path_nlp(self, np.asarray(x, float))
