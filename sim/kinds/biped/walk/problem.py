"""The walk's optimisation: every footstep's gait at once (9 parameters a step), total work
W = sum of the steps' W, each constraint the worst over the steps. Its warm start is the
learned model's gait for each step's terrain descriptors, so the runner refines those and
runs no GA (`Problem.warm_start`); the refinement solves each step's IPOPT problem on its own,
then confirms them side by side (block-diagonal: one NLP, W summed), see `refinement`."""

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
    def descriptors(self) -> np.ndarray:
        """Every step's terrain descriptors (n_steps, 4) as the steps ask for them."""
        return np.array([s.descriptors for s in self.steps], float).reshape(-1, 4)

    @cached_property
    def learned(self) -> np.ndarray:
        """The learned gait of every step (n_steps, 9), one batched prediction, asked at the
        step's descriptors moved into the dataset's range (`GaitModel.clamp`): a step
        outside it (the ditch's 0.27 m step over the crack; flat steps end at 0.22 m in
        the dataset) starts from the nearest gait the model knows, and IPOPT solves it at
        its own length."""
        return self.model.gait(self.model.clamp(self.descriptors))

    def outside_dataset(self) -> list[dict[str, Any]]:
        """The steps whose descriptors the model was not trained on: index, asked, used."""
        used = self.model.clamp(self.descriptors)
        return [
            {"step": k, "asked": [float(v) for v in a], "used": [float(v) for v in u]}
            for k, (a, u) in enumerate(zip(self.descriptors, used, strict=True))
            if not np.allclose(a, u)
        ]

    def warm_start(self) -> np.ndarray:
        return self.learned.reshape(1, -1)

    def refinement(self, x: np.ndarray) -> NLP:
        """Each step's NLP solved on its own first (`BipedProblem.refinement`: its own IPOPT
        iterations, line search and dense polish), then the steps side by side as one NLP
        (W summed) started from those optima, which IPOPT is left only to confirm (no
        iterations: the exact judge, the walk's evaluation, re-checks every step). Why: one
        NLP of all the steps at once did not converge on biped_rough at the 15 mm ZMP margin
        (30 and 100 iterations, every step still 10-28 mm outside it: the learned warm start,
        made at 5 mm), while each step alone becomes feasible within 30 iterations (2-4 s a
        step). The block-diagonal NLP shares one barrier and one line search, so one hard
        step held back all of them."""
        import casadi as ca

        from optim.refine import refine_stages
        from sim.kinds.biped.refine import IPOPT_OPTIONS, parameters

        nlps, solved, alone = [], [], []
        report("steps", 0, len(self.problems))
        for k, (p, xk) in enumerate(zip(self.problems, self.split(x), strict=True)):
            nlp = p.refinement(xk[0])  # on the GA's samples, then the dense polish
            nlps.append(nlp)
            r = refine_stages(nlp, p.objectives, max_iter=p.config.refine.max_iter)
            solved.append(parameters(p, r.w))
            alone.append({"feasible": r.feasible, "status": r.status, "iterations": r.iterations})
            report("steps", k + 1, len(self.problems))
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
            w0=np.concatenate(
                [(P - p.xl) / (p.xu - p.xl) for P, p in zip(solved, self.problems, strict=True)]
            ),
            lbw=np.zeros(self.n_var),
            ubw=np.ones(self.n_var),
            objectives=[work],
            g=ca.vertcat(*g),
            lbg=np.concatenate([n.lbg for n in nlps]),
            ubg=np.concatenate([n.ubg for n in nlps]),
            exact=exact,
            decode=decode,
            info={"steps": len(nlps), "ipopt": IPOPT_OPTIONS | {"max_iter": 0}, "alone": alone},
        )
