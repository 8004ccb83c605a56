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
        `_forces` written out on component arrays: the same field, fewer numpy calls (the
        loop runs a few hundred times per generation)."""
        W = np.atleast_2d(np.asarray(W, float))
        P = len(W)
        cfg = self.cfg
        step, tol2 = cfg.step, cfg.goal_tol**2
        win = cfg.stall_window
        need2 = (cfg.stall_progress * win * step) ** 2
        pad = self.reach
        sx, sy = self.terrain.extent
        gx_, gy_ = self.goal
        zeta, eta, qs = cfg.zeta, cfg.eta, cfg.q_star
        conic = cfg.attraction == "conic"
        w1, w2, w3, w4 = (W[:, i].copy() for i in range(4))
        S = self.max_steps
        px = np.empty((S + 2, P))
        py = np.empty((S + 2, P))
        x = np.full(P, self.start[0])
        y = np.full(P, self.start[1])
        px[0], py[0] = x, y
        d0 = self.goal - self.start
        d0 = d0 / np.linalg.norm(d0)
        ex = np.full(P, d0[0])
        ey = np.full(P, d0[1])
        status = np.zeros(P, np.int8)
        n_points = np.ones(P, np.intp)
        active = np.ones(P, bool)
        last = 0
        xy = np.empty((P, 2))
        for k in range(S):
            xy[:, 0], xy[:, 1] = x, y
            s = self.sample(xy)
            gap = s[:, 2] - self.reach
            hit = active & (gap < 0.0)  # the point taken last step touches a rock: drop it
            if hit.any():
                status[hit] = HIT_ROCK
                n_points[hit] = max(k, 1)
                active &= ~hit
            dx, dy = gx_ - x, gy_ - y
            a = zeta / np.maximum(np.sqrt(dx * dx + dy * dy), 1e-12) if conic else zeta
            g = np.maximum(gap, MIN_GAP)
            mag = np.where(gap < qs, eta * (1.0 / g - 1.0 / qs) / (g * g), 0.0)
            nx, ny = s[:, 3], s[:, 4]
            side = np.where(nx * dy - ny * dx >= 0.0, mag, -mag)  # (-ny, nx) . d
            gp = s[:, 0] * ex + s[:, 1] * ey
            gr = s[:, 1] * ex - s[:, 0] * ey
            sp = gp / np.sqrt(1.0 + gp * gp)
            sr = gr / np.sqrt(1.0 + gr * gr)
            rm = w2 * mag
            ts = w3 * side
            Fx = w1 * a * dx + rm * nx - ts * ny - w4 * (sp * ex - sr * ey)
            Fy = w1 * a * dy + rm * ny + ts * nx - w4 * (sp * ey + sr * ex)
            norm = np.sqrt(Fx * Fx + Fy * Fy)
            ok = norm > 1e-12
            inv = np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)
            ex = np.where(ok, Fx * inv, ex)
            ey = np.where(ok, Fy * inv, ey)
            xn = x + step * ex
            yn = y + step * ey
            arrived = (gx_ - xn) ** 2 + (gy_ - yn) ** 2 <= tol2
            xn = np.where(arrived, gx_, xn)
            yn = np.where(arrived, gy_, yn)
            off = active & ((xn < pad) | (xn > sx - pad) | (yn < pad) | (yn > sy - pad))
            if off.any():
                status[off] = LEFT_TERRAIN
                active &= ~off
            x = np.where(active, xn, x)
            y = np.where(active, yn, y)
            px[k + 1], py[k + 1] = x, y
            n_points[active] = k + 2
            last = k + 1
            stuck = ~ok
            if k + 1 >= win:
                mx = x - px[k + 1 - win]
                my = y - py[k + 1 - win]
                stuck |= mx * mx + my * my < need2
            done_ok = active & arrived
            stalled = active & ~arrived & stuck
            status[done_ok] = ARRIVED
            status[stalled] = STALLED
            active &= ~(done_ok | stalled)
            if not active.any():
                break
        status[active] = OUT_OF_STEPS
        pts = np.stack([px[: last + 1], py[: last + 1]], axis=-1)
        paths = pts.transpose(1, 0, 2)
        idx = np.minimum(np.arange(last + 1)[None], (n_points - 1)[:, None])
        paths = np.take_along_axis(paths, idx[..., None], axis=1)
        final = paths[np.arange(P), n_points - 1]
        return Rollout(
            paths=paths,
            n_points=n_points,
            status=status,
            final_distance=np.linalg.norm(final - self.goal, axis=1),
        )
