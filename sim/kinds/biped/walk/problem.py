"""The walk's optimisation: every footstep's gait at once (9 parameters a step), total work
W = sum of the steps' W, each constraint the worst over the steps. Its warm start is the
learned model's gait for each step's terrain descriptors, so the runner refines those and
runs no GA (`Problem.warm_start`); the refinement is the steps' IPOPT problems side by side
(block-diagonal: one NLP, W summed)."""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np

from sim.core.problem import NLP, Evaluation, Objective, Problem
from sim.core.progress import report
from sim.kinds.biped.config import BipedConfig
from sim.kinds.biped.gait import PARAM_NAMES
from sim.kinds.biped.problem import CONSTRAINTS, BipedProblem
from sim.kinds.biped.walk.footsteps import Step

NP = len(PARAM_NAMES)


def step_config(config, step: Step, steps: int, previous: Step | None = None) -> BipedConfig:
    """The biped config of one footstep (its length, turn, ground) within the walk; the rear
    foot where the `previous` step put it (absent: steady walking)."""
    g = config.gait
    terrain: dict[str, Any] = {"type": "flat", "mu": config.terrain.mu}
    if step.terrain == "slope":
        terrain = {"type": "slope", "angle": step.slope, "mu": config.terrain.mu}
    turn = step.turn if step.side == "left" else -step.turn
    rear: dict[str, float] = {}
    if previous is not None:
        rear_turn = previous.turn if step.side == "left" else -previous.turn
        rear = {"rear_length": previous.length, "rear_turn": rear_turn}
    return BipedConfig.model_validate(
        {
            "name": config.name,
            "kind": "biped",
            "seed": config.seed,
            "robot": config.robot.model_dump(),
            "limits": config.limits.model_dump(),
            "terrain": terrain,
            "gait": {
                "step_length": step.length,
                "step_time": g.step_time,
                "turn": turn,
                "foot_spacing": g.foot_spacing,
                "samples": g.samples,
                "zmp_margin": g.zmp_margin,
                "clearance": g.clearance,
                **rear,
            },
            "refine": config.refine.model_dump(),
            "verify": config.verify.model_dump() | {"steps": steps},
        }
    )


class WalkProblem(Problem):
    objectives = (Objective("work", "min", "J"),)
    constraints = CONSTRAINTS

    def __init__(self, configs: list[BipedConfig], steps: list[Step], model: Any):
        self.configs = configs
        self.steps = steps
        self.model = model
        self.problems = [BipedProblem(c) for c in configs]
        self.n_var = NP * len(configs)
        self.xl = np.concatenate([p.xl for p in self.problems])
        self.xu = np.concatenate([p.xu for p in self.problems])
        self.hv_reference = None

    def split(self, X: np.ndarray) -> list[np.ndarray]:
        X = np.atleast_2d(np.asarray(X, float))
        return [X[:, NP * k : NP * (k + 1)] for k in range(len(self.problems))]

    def evaluate(self, X: np.ndarray) -> Evaluation:
        parts = [p.evaluate(x) for p, x in zip(self.problems, self.split(X), strict=True)]
        F = np.sum([e.F for e in parts], axis=0)
        G = np.max([e.G for e in parts], axis=0)
        return Evaluation(F=F, G=G)

    def decode(self, x: np.ndarray) -> dict[str, Any]:
        x = np.asarray(x, float)
        steps = []
        for k, (p, xk) in enumerate(zip(self.problems, self.split(x[None]), strict=True)):
            ev = p.evaluate(xk)
            st = self.steps[k]
            steps.append(
                {
                    "P_vector": [float(v) for v in xk[0]],
                    "work": float(ev.F[0, 0]),
                    "feasible": bool(ev.feasible[0]),
                    "violated": [n for n, v in zip(CONSTRAINTS, ev.G[0], strict=True) if v > 0],
                    "side": st.side,
                    "length": st.length,
                    "turn": st.turn,
                    "rise": st.rise,
                    "terrain": st.terrain,
                    "landing": list(st.landing),
                }
            )
        ev = self.evaluate(x[None])
        return {
            "P_vector": [float(v) for v in x],
            "work": float(ev.F[0, 0]),
            "steps": steps,
            "feasible_steps": sum(s["feasible"] for s in steps),
            "constraints": {n: float(v) for n, v in zip(CONSTRAINTS, ev.G[0], strict=True)},
        }

    @cached_property
    def learned(self) -> np.ndarray:
        """The learned gait of every step (n_steps, 9), one batched prediction."""
        X = np.array([s.descriptors for s in self.steps], float)
        return self.model.gait(X)

    def warm_start(self) -> np.ndarray:
        return self.learned.reshape(1, -1)

    def refinement(self, x: np.ndarray) -> NLP:
        """The steps' NLPs (on the GA's samples) side by side, W summed."""
        import casadi as ca

        from sim.kinds.biped.refine import IPOPT_OPTIONS, build_nlp

        nlps = []
        report("steps", 0, len(self.problems))
        for k, (p, xk) in enumerate(zip(self.problems, self.split(x), strict=True)):
            nlps.append(build_nlp(p, xk[0], 1))
            report("steps", k + 1, len(self.problems))  # about 0.8 s a step
        w = ca.MX.sym("w", self.n_var)
        work, g = 0, []
        for k, n in enumerate(nlps):
            f = ca.Function(f"step{k}", [n.w], [n.objectives[0], n.g])
            wk, gk = f(w[NP * k : NP * (k + 1)])
            work = work + wk
            g.append(gk)
        lo = np.concatenate([p.xl for p in self.problems])
        span = np.concatenate([p.xu - p.xl for p in self.problems])

        def exact(W: np.ndarray) -> Evaluation:
            return self.evaluate(lo + span * np.asarray(W, float))

        def decode(wv: np.ndarray) -> dict[str, Any]:
            return self.decode(lo + span * np.asarray(wv, float))

        return NLP(
            w=w,
            w0=np.concatenate([n.w0 for n in nlps]),
            lbw=np.zeros(self.n_var),
            ubw=np.ones(self.n_var),
            objectives=[work],
            g=ca.vertcat(*g),
            lbg=np.concatenate([n.lbg for n in nlps]),
            ubg=np.concatenate([n.ubg for n in nlps]),
            exact=exact,
            decode=decode,
            info={"steps": len(nlps), "ipopt": IPOPT_OPTIONS},
        )
