"""The GA Problem of one biped step: P within [xl, xu], minimise the work
W = sum_i int |tau_i theta_dot_i| dt, subject to G <= 0 (ZMP, reach, joint limits, ground
forces, swing-foot clearance), evaluated for the whole population at once with numpy."""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np

from sim.core.problem import NLP, Evaluation, Objective, Problem
from sim.kinds.biped import gait
from sim.kinds.biped.config import BipedConfig
from sim.kinds.biped.model import JOINTS

#: constraint names and units (each G <= 0 when satisfied)
CONSTRAINTS = ("zmp", "reach", "joint_limits", "normal_force", "friction", "clearance")
CONSTRAINT_UNITS = ("m", "m", "rad", "weight", "weight", "m")
#: stand-in for W and G of a gait whose numbers are not finite (a degenerate ground force)
BAD = 1e6


class BipedProblem(Problem):
    objectives = (Objective("work", "min", "J"),)
    constraints = CONSTRAINTS

    def __init__(self, config: BipedConfig):
        self.config = config
        self.setup = gait.make_setup(config)
        self.n_var = len(gait.PARAM_NAMES)
        self.xl, self.xu = gait.bounds(self.setup, config)
        self.hv_reference = None

    # -- exact, vectorised -------------------------------------------------------------
    def step(self, X: np.ndarray, samples: tuple[int, ...] | None = None) -> gait.StepArrays:
        """The sampled step of each row of X."""
        return gait.evaluate(self.setup, X, samples)

    def constraint_values(self, arr: gait.StepArrays) -> np.ndarray:
        """G (pop, 6) from a sampled step."""
        s, g = self.setup, self.config.gait
        lim = s.model.limits
        joint = np.maximum(lim[:, 0] - arr.q, arr.q - lim[:, 1]).max(axis=(1, 2))
        G = np.column_stack(
            [
                (g.zmp_margin - arr.margin).max(axis=1),
                (arr.reach - s.model.reach).max(axis=(1, 2)),
                joint,
                ((g.min_normal_force * s.weight - arr.fn) / s.weight).max(axis=1),
                ((arr.ft - s.mu * arr.fn) / s.weight).max(axis=1),
                (-arr.gap).max(axis=1),
            ]
        )
        return G

    def dense_constraints(self, x: np.ndarray, factor: int | None = None) -> np.ndarray:
        """G of one gait with every constraint sampled `factor` (default gait.dense_factor)
        times as densely, the ZMP against the support polygon itself (no safety margin)."""
        f = factor or self.config.gait.dense_factor
        arr = self.step(np.asarray(x, float)[None], tuple(n * f for n in self.setup.samples))
        G = self.constraint_values(arr)[0]
        G[0] = float((-arr.margin).max())
        return G

    def evaluate(self, X: np.ndarray) -> Evaluation:
        arr = self.step(X)
        W = arr.work()
        G = self.constraint_values(arr)
        bad = ~np.isfinite(W) | ~np.all(np.isfinite(G), axis=1)
        W = np.where(bad, BAD, W)
        G = np.where(bad[:, None], BAD, np.nan_to_num(G, nan=BAD, posinf=BAD, neginf=BAD))
        return Evaluation(F=W[:, None], G=G)

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        """P, W, the ZMP margin, the knots and a summary of the joint trajectories."""
        x = np.asarray(x, float)
        arr = self.step(x[None])
        W = float(arr.work()[0])
        G = self.constraint_values(arr)[0]
        work = np.einsum("n,nj->j", arr.w[0], np.abs(arr.power[0]))
        joints = {
            name: {
                "min": float(arr.q[0, :, j].min()),
                "max": float(arr.q[0, :, j].max()),
                "peak_torque": float(np.abs(arr.tau[0, :, j]).max()),
                "work": float(work[j]),
            }
            for j, name in enumerate(JOINTS)
        }
        s = self.setup
        out = {
            "P": {n: float(v) for n, v in zip(gait.PARAM_NAMES, x, strict=True)},
            "P_vector": [float(v) for v in x],
            "work": W,
            "zmp_margin": float(arr.margin[0].min()),
            "zmp_margin_dense": -float(self.dense_constraints(x)[0]),
            "knots": [float(k) for k in np.ravel(gait.knots(s, x[0]))],
            "constraints": {n: float(v) for n, v in zip(CONSTRAINTS, G, strict=True)},
            "violated": [n for n, v in zip(CONSTRAINTS, G, strict=True) if v > 0],
            "joints": joints,
            "step": {
                "length": s.L,
                "time": s.T,
                "rise": s.rise,
                "slope": s.slope,
                "turn": s.turn,
            },
        }
        if s.turn != 0.0:
            # a steady turn alternates this step and the mirror image of the step turning the
            # other way (the other foot's): same P, judged too
            ev = self.mirror.evaluate(x[None])
            out["mirror_step"] = {
                "work": float(ev.F[0, 0]),
                "feasible": bool(ev.feasible[0]),
                "constraints": {n: float(v) for n, v in zip(CONSTRAINTS, ev.G[0], strict=True)},
            }
        return out

    @cached_property
    def mirror(self) -> BipedProblem:
        """The same step turning the other way (the walk's odd steps, mirrored)."""
        g = self.config.gait
        return BipedProblem(
            self.config.model_copy(update={"gait": g.model_copy(update={"turn": -g.turn})})
        )

    def warm_start(self) -> np.ndarray | None:
        """With `gait.warm_start`, the learned model's P for this step's terrain descriptors
        (one row): the runner then refines it instead of running the GA."""
        model = self.learned_model
        if model is None:
            return None
        from sim.kinds.biped.learned import descriptors

        return model.gait(descriptors(self.config)[None])

    @cached_property
    def learned_model(self):
        """The `learned.GaitModel` of `gait.warm_start`, or None."""
        name = self.config.gait.warm_start
        if name is None:
            return None
        from sim.kinds.biped import learned

        if self.config.warm_start_file is not None:
            return learned.load_cached(str(self.config.warm_start_file))
        return learned.shipped(name)

    # -- smooth twin for CasADi ----------------------------------------------------------
    @cached_property
    def smooth(self):
        """The CasADi functions of one sample per segment (built once per problem)."""
        from sim.kinds.biped.refine import SmoothStep

        return SmoothStep(self)

    def refinement(self, x: np.ndarray, dense: int | None = None) -> NLP:
        """IPOPT on the GA's samples; then, unless that optimum keeps every constraint at
        `gait.dense_factor` times the samples too (the ZMP inside the support polygon between
        them), a few iterations more with the dense NLP (`NLP.then`). With `dense`, one NLP
        sampled that densely."""
        from sim.kinds.biped.refine import DENSE_POLISH_ITER, build_nlp, parameters

        x = np.asarray(x, float)
        if dense is not None:
            return build_nlp(self, x, dense)
        nlp = build_nlp(self, x, 1)

        def then(w: np.ndarray, feasible: bool) -> NLP | None:
            P = parameters(self, w)
            if feasible and np.all(self.dense_constraints(P) <= 0.0):
                return None
            polish = build_nlp(self, P, self.config.gait.dense_factor)
            polish.info["ipopt"] = polish.info["ipopt"] | {"max_iter": DENSE_POLISH_ITER}
            return polish

        nlp.then = then
        return nlp
