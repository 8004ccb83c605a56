"""The lecture's potential field for a rover on 3D terrain, and its rollout for a whole GA
population at once.

F = w1 F_att + w2 F_rep + w3 F_tan + w4 F_grad, with

- F_att = -grad U_att: U_att = zeta d (conic, unit pull) or zeta d^2 / 2 (parabolic);
- F_rep = -grad U_rep, U_rep = eta/2 (1/D - 1/Q*)^2 for D <= Q*, where D is the gap between the
  rover's reach (the circle holding its wheels) and the nearest rock: eta (1/D - 1/Q*) / D^2
  along the clearance gradient;
- F_tan: F_rep's size, turned 90 degrees round the rock towards the side of the goal;
- F_grad: down the terrain's slope as the chassis feels it: with heading e, lateral l and the
  footprint-smoothed gradient g, pitch = atan(g.e), roll = atan(g.l) and
  F_grad = -(sin(pitch) e + sin(roll) l), the share of gravity along the tilted chassis.

The path advances `step` m along F / |F| until it is within `goal_tol` of the goal (the goal
is then its last point), or fails: a stall (the net advance over `stall_window` steps is below
`stall_progress` of the steps taken: a local minimum or an oscillation), a rock (gap < 0), the
terrain's edge, or the step budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kinds.rover.config import PlannerConfig
from sim.kinds.rover.terrain import Terrain

RUNNING, ARRIVED, STALLED, HIT_ROCK, LEFT_TERRAIN, OUT_OF_STEPS = range(6)
REASONS = {
    RUNNING: "running",
    ARRIVED: "arrived",
    STALLED: "stalled in a local minimum of the field",
    HIT_ROCK: "ran into a rock",
    LEFT_TERRAIN: "left the terrain",
    OUT_OF_STEPS: "step budget used up before the goal",
}
#: smallest gap (m) in the repulsive law, where 1/D^3 would blow up
MIN_GAP = 1e-3


@dataclass(frozen=True)
class Rollout:
    """Paths of a population: (P, S, 2) points, the first `n_points[p]` of row p valid (the
    rest repeat its last point); `status` codes as in REASONS."""

    paths: np.ndarray
    n_points: np.ndarray
    status: np.ndarray
    final_distance: np.ndarray

    @property
    def arrived(self) -> np.ndarray:
        return self.status == ARRIVED

    def path(self, p: int) -> np.ndarray:
        return self.paths[p, : self.n_points[p]]


class PotentialField:
    """The field of one scenario: terrain maps, start, goal, planner constants."""

    def __init__(
        self,
        terrain: Terrain,
        planner: PlannerConfig,
        start: tuple[float, float],
        goal: tuple[float, float],
        reach: float,
    ):
        self.terrain = terrain
        self.cfg = planner
        self.start = np.asarray(start, float)
        self.goal = np.asarray(goal, float)
        self.reach = reach
        # one lookup per step: footprint gradient (2), clearance (1), clearance gradient (2)
        self.sample = terrain.sampler("grad_fp", "clearance", "clearance_grad")
        dist = float(np.linalg.norm(self.goal - self.start))
        self.max_steps = int(np.ceil(planner.max_length * dist / planner.step)) + 1

    def forces(self, q: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """The four unweighted forces (4, P, 2) at points q (P, 2) for unit headings (P, 2)."""
        s = self.sample(q)
        return self._forces(q, heading, s)[0]

    def _forces(self, q: np.ndarray, e: np.ndarray, s: np.ndarray):
        cfg = self.cfg
        d = self.goal - q
        dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        if cfg.attraction == "conic":
            att = cfg.zeta * d / np.maximum(dist, 1e-12)[:, None]
        else:
            att = cfg.zeta * d
        gap = s[:, 2] - self.reach
        g = np.maximum(gap, MIN_GAP)
        mag = np.where(gap < cfg.q_star, cfg.eta * (1.0 / g - 1.0 / cfg.q_star) / g**2, 0.0)
        n = s[:, 3:5]
        rep = mag[:, None] * n
        t = np.column_stack([-n[:, 1], n[:, 0]])
        side = np.where(t[:, 0] * d[:, 0] + t[:, 1] * d[:, 1] >= 0.0, 1.0, -1.0)
        tan = (mag * side)[:, None] * t
        lat = np.column_stack([-e[:, 1], e[:, 0]])
        gp = s[:, 0] * e[:, 0] + s[:, 1] * e[:, 1]
        gr = s[:, 0] * lat[:, 0] + s[:, 1] * lat[:, 1]
        sin_p = gp / np.sqrt(1.0 + gp**2)  # sin(atan(x))
        sin_r = gr / np.sqrt(1.0 + gr**2)
        grad = -(sin_p[:, None] * e + sin_r[:, None] * lat)
        return np.stack([att, rep, tan, grad]), dist, gap

    def rollout(self, W: np.ndarray) -> Rollout:
        """Integrate the paths of all weight vectors W (P, 4) together. The step is
        `_forces` written out with plane vectors as complex numbers: the same field in fewer
        numpy calls (the loop runs a few hundred times per generation)."""
        W = np.atleast_2d(np.asarray(W, float))
        P = len(W)
        cfg = self.cfg
        step, tol = cfg.step, cfg.goal_tol
        win = cfg.stall_window
        need = cfg.stall_progress * win * step
        pad = self.reach
        sx, sy = self.terrain.extent
        goal = complex(self.goal[0], self.goal[1])
        zeta, eta, qs = cfg.zeta, cfg.eta, cfg.q_star
        conic = cfg.attraction == "conic"
        w1, w2, w3, w4 = (W[:, i].copy() for i in range(4))
        S = self.max_steps
        pts = np.empty((S + 2, P), complex)
        q = np.full(P, complex(self.start[0], self.start[1]))
        pts[0] = q
        d0 = goal - pts[0, 0]
        e = np.full(P, d0 / abs(d0))  # heading, unit
        status = np.zeros(P, np.int8)
        n_points = np.ones(P, np.intp)
        active = np.ones(P, bool)
        last = 0
        xy = np.empty((P, 2))
        for k in range(S):
            xy[:, 0], xy[:, 1] = q.real, q.imag
            s = self.sample(xy)
            gap = s[:, 2] - self.reach
            hit = active & (gap < 0.0)  # the point taken last step touches a rock: drop it
            if hit.any():
                status[hit] = HIT_ROCK
                n_points[hit] = max(k, 1)
                active &= ~hit
            d = goal - q
            att = zeta * d / np.maximum(np.abs(d), 1e-12) if conic else zeta * d
            g = np.maximum(gap, MIN_GAP)
            mag = np.where(gap < qs, eta * (1.0 / g - 1.0 / qs) / (g * g), 0.0)
            n = s[:, 3] + 1j * s[:, 4]  # away from the rock
            # tangential: n turned +-90 degrees, to the side of the goal
            side = np.where((n.conjugate() * d).imag >= 0.0, 1j, -1j)
            c = e.conjugate() * (s[:, 0] + 1j * s[:, 1])  # (pitch, roll) slopes, body frame
            sp = c.real / np.sqrt(1.0 + c.real * c.real)  # sin(atan(.))
            sr = c.imag / np.sqrt(1.0 + c.imag * c.imag)
            F = w1 * att + (w2 + w3 * side) * mag * n - w4 * (sp + 1j * sr) * e
            norm = np.abs(F)
            ok = norm > 1e-12
            e = np.where(ok, F / np.where(ok, norm, 1.0), e)
            qn = q + step * e
            arrived = np.abs(goal - qn) <= tol
            qn = np.where(arrived, goal, qn)
            off = active & (
                (qn.real < pad) | (qn.real > sx - pad) | (qn.imag < pad) | (qn.imag > sy - pad)
            )
            if off.any():
                status[off] = LEFT_TERRAIN
                active &= ~off
            q = np.where(active, qn, q)
            pts[k + 1] = q
            n_points[active] = k + 2
            last = k + 1
            stuck = ~ok
            if k + 1 >= win:
                stuck |= np.abs(q - pts[k + 1 - win]) < need
            done_ok = active & arrived
            stalled = active & ~arrived & stuck
            status[done_ok] = ARRIVED
            status[stalled] = STALLED
            active &= ~(done_ok | stalled)
            if not active.any():
                break
        status[active] = OUT_OF_STEPS
        z = pts[: last + 1].T  # (P, S)
        idx = np.minimum(np.arange(last + 1)[None], (n_points - 1)[:, None])
        z = np.take_along_axis(z, idx, axis=1)
        paths = np.stack([z.real, z.imag], axis=-1)
        final = z[np.arange(P), n_points - 1]
        return Rollout(
            paths=paths,
            n_points=n_points,
            status=status,
            final_distance=np.abs(final - goal),
        )
