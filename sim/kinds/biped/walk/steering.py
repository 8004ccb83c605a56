"""Footstep steering: each step of the walk re-anchored to the stance foot as it MEASURED is.

Why: the walk's joint plan is relative to the stance foot (every step's gait is a joint
trajectory from its stance sole), so where a foot lands a little off (short by 1-4 cm, its yaw
0.01-0.05 rad off on biped_rough) every later step is laid from that error and the errors add
up: on biped_rough the walked stance feet were 0.27 m from the planned footholds after 12
steps, on ground the plan never checked. Strategy chosen: a foothold controller at the step
change (capture of the plan's footholds, not of the path): at the start of step k (both feet
down) the stance foot's pose and the rear foot's are measured (forward kinematics of the
measured joints and base), the step's length L and turn psi are solved so that the swing foot
lands on the PLANNED foothold of step k (least squares over the landing's x, y and, lightly,
its yaw, within the footstep limits; aimed against the learned bias of the landings: the robot
lands 2-4 cm short of a step on the rough mesh, so the miss of each landing against where it
was sent, in its own frame, is integrated with gain `bias_gain`), its rear foot is set where it
is measured, its gait P moves by the learned model's change between the planned and the new
descriptors (a first-order move of the optimum; no IPOPT in the loop, which would stop the walk
2-4 s a step), and its plan rows (joints, rates, torques, planned ZMP, pelvis, centre of mass,
stance sole) are rebuilt by `make_walk_plan` from the measured stance pose, with the joints
blended from the step before as the plan does. Chosen over a ZMP/whole-body QP because the
drift is kinematic (the steps are walked, just not where planned) and this keeps the optimised
gaits; the ankle strategy of `PlannedController` still runs inside each step.

The controller mutates the walk's `Plan` in place (rows of the steps to come only), so the
walk's records and summary compare the walk with the plan it was actually given.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.config import BipedConfig
from sim.kinds.biped.model import LEFT_FOOT_LINK, RIGHT_FOOT_LINK, BipedModel
from sim.kinds.biped.walk.footsteps import landing_of, turn_limit

#: m of landing position error worth one rad of landing yaw error in the fit
YAW_WEIGHT = 0.05
#: most change of a step's length (m) and turn (rad) from its plan (0.05 m lengthened the
#: step after biped_ditch's crack step to 0.21 m, and the walker fell on it)
MAX_LENGTH_CHANGE = 0.03
MAX_TURN_CHANGE = 0.1
#: most learned landing bias: forward, outward (m), yaw (rad)
BIAS_LIMIT = np.array([0.04, 0.03, 0.1])
PLAN_FIELDS = ("q", "qd", "tau", "zmp", "pelvis", "pelvis_yaw", "com", "stance_sole", "stance_yaw")


def wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def foot_poses(model: BipedModel, obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """Sole point under the ankle and yaw (x, y, z, yaw) of each foot from an observation
    (base position and yaw-pitch-roll, joint angles): the model's forward kinematics."""
    yaw, pitch, roll = obs["base"]["yaw_pitch_roll"]
    r0 = sp.rot(2, math.cos(yaw), math.sin(yaw))
    r0 = sp.rotate_about(r0, 1, math.cos(pitch), math.sin(pitch))
    r0 = sp.rotate_about(r0, 0, math.cos(roll), math.sin(roll))
    p0 = tuple(float(v) for v in obs["base"]["position"])
    kin = dy.forward_kinematics(sp.NP, model, p0, r0, list(obs["joints"]["q"]))
    out = {}
    for side, link in (("left", LEFT_FOOT_LINK), ("right", RIGHT_FOOT_LINK)):
        R = np.array(kin.R[link], float)
        sole = np.array(kin.p[link], float) - model.ankle_height * R[:, 2]
        out[side] = np.array([*sole, math.atan2(R[1, 0], R[0, 0])])
    return out


def solve_step(
    stance: np.ndarray,
    side: str,
    target: np.ndarray,
    d: float,
    planned: tuple[float, float],
    length_range: tuple[float, float],
    max_turn: float,
    turn_free: bool = True,
) -> tuple[float, float]:
    """(L, turn) of the step from the measured `stance` (x, y, z, yaw) whose landing
    (`landing_of`) is nearest the `target` foothold (x, y, _, yaw): position error plus
    `YAW_WEIGHT` times the yaw error, within the footstep limits and `MAX_*_CHANGE` of the
    `planned` (L, turn); without `turn_free` (a step that rises or falls) the turn stays 0."""
    L0, psi0 = planned
    lo_L = max(length_range[0], L0 - MAX_LENGTH_CHANGE)
    hi_L = min(length_range[1], L0 + MAX_LENGTH_CHANGE)
    if not turn_free:
        lo_t, hi_t = -1e-9, 1e-9
    else:
        lo_t = max(-max_turn, psi0 - MAX_TURN_CHANGE)
        hi_t = min(max_turn, psi0 + MAX_TURN_CHANGE)
    st = tuple(float(v) for v in stance)

    def residual(v: np.ndarray) -> np.ndarray:
        land = landing_of(st, side, float(v[0]), float(v[1]), d, 0.0)
        return np.array(
            [
                land[0] - target[0],
                land[1] - target[1],
                YAW_WEIGHT * wrap(land[3] - float(target[3])),
            ]
        )

    x0 = np.clip([L0, psi0 if turn_free else 0.0], [lo_L, lo_t], [hi_L, hi_t])
    if hi_L - lo_L < 1e-9:
        return float(x0[0]), float(x0[1])
    sol = least_squares(residual, x0, bounds=([lo_L, lo_t], [hi_L, hi_t + 1e-12]), xtol=1e-10)
    return float(sol.x[0]), float(sol.x[1]) if turn_free else 0.0


class Steering:
    """The walk's controller: at every step change the step re-anchored to the measured
    stance foot (see the module docstring); in between `inner` (the plan with its ankle
    strategy) drives the joints from the plan's rows, which this rewrites in place."""

    def __init__(
        self,
        plan: Any,
        configs: list[BipedConfig],
        Ps: list[np.ndarray],
        steps: list[Any],
        model: Any,
        inner: Any,
        footsteps: Any,
        dt: float,
        bias_gain: float = 0.5,
        steppable: Callable[[tuple[float, float, float, float]], str] | None = None,
    ) -> None:
        self.plan, self.inner = plan, inner
        self.configs = list(configs)
        self.Ps = [np.asarray(P, float) for P in Ps]
        self.steps = steps
        self.model = model  # the learned gait model
        self.robot = None
        self.footsteps, self.dt, self.steppable = footsteps, dt, steppable
        self.length_range = (footsteps.min_step, footsteps.max_step)
        self.n_per = round(configs[0].gait.step_time / dt)
        #: the planned footholds (the targets; the plan's own list follows the walk)
        self.targets = [np.array([*f["sole"], f["yaw"]], float) for f in plan.footholds]
        #: per step change: measured stance pose, its error to the plan, the chosen L and turn
        self.log: list[dict[str, Any]] = []
        #: how the walked landings miss the commanded ones (forward, outward, yaw), learned;
        #: the yaw in common (a mirrored, toe-out yaw bias made biped_rough fall at 5.5 s:
        #: the alternating yaw misses there are the walk's own swing, not the feet's)
        self.bias = np.zeros(3)
        self.bias_gain = bias_gain

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        k, r = divmod(step, self.n_per)
        if r == 0 and 0 < k < len(self.configs):
            self.replan(k, obs)
        return self.inner(step, t, obs)

    def _robot(self):
        if self.robot is None:
            from sim.kinds.biped.model import build_model

            self.robot = build_model(self.configs[0])
        return self.robot

    def replan(self, k: int, obs: dict[str, Any]) -> None:
        """Step k laid again from the measured stance foot, aimed at its planned foothold."""
        from sim.kinds.biped.exudyn_model import make_walk_plan

        side = "left" if k % 2 == 0 else "right"
        other = "right" if side == "left" else "left"
        feet = foot_poses(self._robot(), obs)
        stance, rear = feet[side], feet[other]
        planned_stance = self.targets[k + 1]
        # the last landing's miss (the foot now in stance against where it was sent), in
        # that landing's frame, outward positive, updates the bias each step aims against
        sent = np.array([*self.plan.footholds[k + 1]["sole"], self.plan.footholds[k + 1]["yaw"]])
        out = 1.0 if side == "left" else -1.0  # the landed foot's outward side
        cs, sn = math.cos(sent[3]), math.sin(sent[3])
        ex, ey = stance[0] - sent[0], stance[1] - sent[1]
        miss = np.array([cs * ex + sn * ey, out * (-sn * ex + cs * ey), wrap(stance[3] - sent[3])])
        # clipped: a step held at its length or turn limit misses again, and an unbounded
        # integral would wind up
        self.bias = np.clip(self.bias + self.bias_gain * miss, -BIAS_LIMIT, BIAS_LIMIT)
        target = self.targets[k + 2].copy()
        ct, st_ = math.cos(target[3]), math.sin(target[3])
        b_out = -out * self.bias[1]  # the foot landing now is the other one
        target[0] -= ct * self.bias[0] - st_ * b_out
        target[1] -= st_ * self.bias[0] + ct * b_out
        target[3] -= self.bias[2]
        step, cfg = self.steps[k], self.configs[k]
        d = 0.5 * cfg.spacing
        flat = step.terrain == "flat"
        last_L = self.configs[k - 1].gait.step_length
        L, turn = solve_step(
            stance,
            side,
            target,
            d,
            (step.length, step.turn),
            self.length_range,
            turn_limit(self.footsteps, step.length, max(last_L, step.length)),
            turn_free=flat,
        )
        if self.steppable is not None:
            # the new landing must rest on steppable ground (a crack beside it), else the
            # planned step from where the stance foot is
            land = landing_of(tuple(float(v) for v in stance), side, L, turn, d, 0.0)
            if self.steppable(land):
                L, turn = step.length, step.turn
        # the rear foot in the step's own frame (mirrored on a right-foot stance)
        sign = 1.0 if side == "left" else -1.0
        c, s = math.cos(stance[3]), math.sin(stance[3])
        dx, dy_ = rear[0] - stance[0], rear[1] - stance[1]
        x_r = c * dx + s * dy_
        # (within the gait's bounds: a robot about to fall can have its feet 0.6 rad apart)
        rear_turn = float(np.clip(-sign * wrap(rear[3] - stance[3]), -0.5, 0.5))
        cr, sr = math.cos(-rear_turn / 2), math.sin(-rear_turn / 2)
        rear_length = float(np.clip((sr * 2 * d - x_r) / max(cr, 1e-6), 0.02, 0.4))
        rise = float(target[2] - stance[2])
        new, P, how = self._gait(k, L, turn, rear_length, rear_turn, rise, flat)
        L, turn = new.gait.step_length, sign * new.gait.turn
        self.configs[k] = new
        self.Ps[k] = P
        # lay step k after the step before it (the joints blend from its end), the list
        # starting on a left-foot step as make_walk_plan lays them
        first = k - 1 if (k - 1) % 2 == 0 else k - 2
        part = make_walk_plan(
            self.configs[first : k + 1], self.Ps[first : k + 1], self.dt, np.zeros(3), 0.0
        )
        a = (k - first) * self.n_per
        rows = slice(a, a + self.n_per)
        o_plan, yaw_plan = part.stance_sole[a], float(part.stance_yaw[a])
        dyaw = float(stance[3]) - yaw_plan
        cz, sz = math.cos(dyaw), math.sin(dyaw)
        R = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])

        def place(p: np.ndarray) -> np.ndarray:
            return (p - o_plan) @ R.T + stance[:3]

        i0 = k * self.n_per
        dst = slice(i0, i0 + self.n_per)
        plan = self.plan
        plan.q[dst] = part.q[rows]
        plan.qd[dst] = part.qd[rows]
        plan.tau[dst] = part.tau[rows]
        for name in ("zmp", "pelvis", "com", "stance_sole"):
            getattr(plan, name)[dst] = place(getattr(part, name)[rows])
        plan.pelvis_yaw[dst] = part.pelvis_yaw[rows] + dyaw
        plan.stance_yaw[dst] = part.stance_yaw[rows] + dyaw
        land = part.footholds[-1]
        plan.footholds[k + 2] = {
            "side": land["side"],
            "sole": place(np.asarray(land["sole"], float)).tolist(),
            "yaw": float(land["yaw"]) + dyaw,
        }
        self.log.append(
            {
                "step": k,
                "stance": [float(v) for v in stance],
                "stance_error": float(np.linalg.norm(stance[:2] - planned_stance[:2])),
                "stance_yaw_error": wrap(float(stance[3] - planned_stance[3])),
                "miss": [float(v) for v in miss],
                "bias": [float(v) for v in self.bias],
                "length": L,
                "turn": turn,
                "planned_length": step.length,
                "planned_turn": step.turn,
                "gait": how,
            }
        )

    def _gait(
        self,
        k: int,
        L: float,
        turn: float,
        rear_length: float,
        rear_turn: float,
        rise: float,
        flat: bool,
    ) -> tuple[BipedConfig, np.ndarray, str]:
        """Step k's config and P at the new length and turn: P moved by the learned model's
        change ("moved"), else the planned P as it is ("planned P"), else the planned length
        and turn from the measured feet ("planned step"): the first whose gait the step's
        own evaluation finds feasible (the ZMP margin, reach, joint limits, ground forces),
        else the least violating. A step at its limits can move the learned P out of the
        region where the gait is feasible (biped_rough: 185 J planned for one step)."""
        from sim.kinds.biped.problem import BipedProblem

        step, cfg = self.steps[k], self.configs[k]
        sign = 1.0 if k % 2 == 0 else -1.0
        asked = np.array([[step.slope, 0.0, step.turn, step.length], [0.0, 0.0, turn, L]])
        options = []
        for name, (L_, t_) in (
            ("moved", (L, turn)),
            ("planned P", (L, turn)),
            ("planned step", (step.length, step.turn if flat else 0.0)),
        ):
            gait = cfg.gait.model_dump() | {
                "step_length": L_,
                "turn": sign * t_,
                "rear_length": rear_length,
                "rear_turn": rear_turn,
            }
            terrain = cfg.terrain.model_dump()
            if not flat:
                terrain["angle"] = math.atan2(rise, L_)
                asked[1, 0] = terrain["angle"]
            new = BipedConfig.model_validate(cfg.model_dump() | {"gait": gait, "terrain": terrain})
            P = self.Ps[k]
            problem = BipedProblem(new)
            if name == "moved":  # kept inside the box IPOPT searched
                gp = self.model.gait(self.model.clamp(asked))
                P = np.clip(P + (gp[1] - gp[0]), problem.xl, problem.xu)
            ev = problem.evaluate(P[None])
            if bool(ev.feasible[0]):
                return new, P, name
            options.append((float(np.maximum(ev.G[0], 0).sum()), name, new, P))
        violation, name, new, P = min(options, key=lambda o: o[0])
        return new, P, f"{name} (infeasible by {violation:.3g})"
