"""Wavefront footstep planning (lecture 20): fast marching on the terrain's speed map, the path
down the arrival time's gradient, and footsteps along it within the gait's reach and turning
limits, each step described for the learned gait model.

- Speed F (see `walk.config.SpeedConfig`): 1 over the product of (1 + (|grad h| / g)^2),
  (1 + sv / v) and (1 + ((h - h_start) / d)^2); obstacles masked.
- Arrival time T: `skfmm.travel_time` of the wave started at the goal (a small disk); the
  path from the start follows -grad T (bilinear) until the goal.
- Footsteps: the walk's own foothold recurrence (`sim.kinds.biped.exudyn_model.make_walk_plan`
  lays the steps out the same way): step k from stance pose (origin, heading) with length L
  and turn psi puts the swing foot at origin + Rz(heading) M (L cos(psi/2) + 2d sin(psi/2),
  +-(L sin(psi/2) - 2d cos(psi/2))), M mirroring the right-foot steps. Each step aims at the
  path point `lookahead` ahead (turn within `max_turn`, zero on a step that rises or falls:
  the gait turns on flat ground only), its length the nominal one, or the nearest within
  [min_step, max_step] and `max_change` of the last whose sole lands on steppable ground (off
  obstacles, the ground under the sole within `sole_tol` of its plane).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from sim.kinds.biped.walk.terrain import WalkGround

#: speed (share of flat ground's) over cells stepped over, and the least speed anywhere
STEP_OVER_SPEED = 0.3
MIN_SPEED = 1e-3


class PlanningError(RuntimeError):
    """No path or no foothold: says where."""


def speed_map(ground: WalkGround, config) -> np.ndarray:
    sp = config.speed
    rel = ground.heights - ground.h_start
    f = (1.0 + (ground.gradient / sp.gradient) ** 2) * (1.0 + ground.variance / sp.variance)
    f *= 1.0 + (rel / sp.height) ** 2
    F = 1.0 / f
    # cells the robot steps over (obstacles narrower than speed.step_over) cost their width
    # at a fixed share of the flat-ground speed, not their (vertical) walls'
    over = (ground.too_steep | ground.too_deep) & ~ground.obstacle
    F = np.where(over, STEP_OVER_SPEED, F)
    return np.maximum(F, MIN_SPEED)


def arrival_time(ground: WalkGround, config, speed: np.ndarray | None = None) -> np.ma.MaskedArray:
    """T (s, with F in m/s) from the goal; masked on obstacles and where the wave never goes."""
    import skfmm

    res = ground.resolution
    ny, nx = ground.shape
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    gx, gy = config.goal
    phi = np.hypot(X - gx, Y - gy) - max(config.speed.goal_radius, 1.5 * res)
    phi = np.ma.MaskedArray(phi, mask=ground.obstacle)
    F = speed if speed is not None else speed_map(ground, config)
    return skfmm.travel_time(phi, np.maximum(F, 1e-6), dx=float(res), order=2)


def descend(T: np.ma.MaskedArray, ground: WalkGround, start, goal, tol: float) -> np.ndarray:
    """The path (k, 2) from start down the arrival time to within `tol` of the goal:
    steepest descent over the 8 neighbours of each cell (T decreases at every move, so it
    cannot stall or circle), then smoothed over 5 cells and resampled every 2 cells."""
    res = ground.resolution
    t = np.ma.filled(T, np.nan)
    j, i = ground.cell(start)
    if not np.isfinite(t[j, i]):
        raise PlanningError(f"the wave from the goal {goal} never reaches the start {start}")
    t = np.where(np.isfinite(t), t, np.inf)
    ny, nx = t.shape
    goal = np.asarray(goal, float)
    cells = [(j, i)]
    moves = [(a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0)]
    for _ in range(ny * nx):
        if math.hypot(i * res - goal[0], j * res - goal[1]) <= tol:
            break
        best, nxt = t[j, i], None
        for a, b in moves:
            jj, ii = j + a, i + b
            if 0 <= jj < ny and 0 <= ii < nx:
                # the drop per metre: diagonal moves are longer
                v = t[jj, ii]
                if v < best:
                    best, nxt = v, (jj, ii)
        if nxt is None:
            raise PlanningError(f"the arrival time has a pit at ({i * res:.2f}, {j * res:.2f})")
        j, i = nxt
        cells.append(nxt)
    else:  # pragma: no cover - T decreases strictly, the loop ends
        raise PlanningError("the path down the arrival time does not reach the goal")
    path = np.array([(i_ * res, j_ * res) for j_, i_ in cells] + [tuple(goal)], float)
    if len(path) > 5:
        k = np.ones(5) / 5
        inner = np.column_stack(
            [np.convolve(path[:, 0], k, "valid"), np.convolve(path[:, 1], k, "valid")]
        )
        path = np.vstack([path[:1], inner, path[-1:]])
    path[0] = start
    return _resample(path, 2 * res)


def _resample(path: np.ndarray, ds: float) -> np.ndarray:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(s[-1] / ds) + 1)
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, path[:, 0]), np.interp(u, s, path[:, 1])])


@dataclass(frozen=True)
class Step:
    """One step: the walk's step k with stance foot `stance` (x, y, z, yaw), landing the swing
    foot at `landing`; L (m), turn (rad, heading change), rise (m) and the terrain type the
    learned model and the gait see."""

    index: int
    side: str  # stance foot: "left" (even steps) or "right"
    stance: tuple[float, float, float, float]
    landing: tuple[float, float, float, float]
    length: float
    turn: float
    rise: float
    terrain: str  # flat, slope

    @property
    def slope(self) -> float:
        return math.atan2(self.rise, self.length) if self.terrain == "slope" else 0.0

    @property
    def descriptors(self) -> tuple[float, float, float, float]:
        """(slope, stair_height, turn, step_length) as the gait dataset has them."""
        return (self.slope, 0.0, self.turn, self.length)


@dataclass
class FootstepPlan:
    path: np.ndarray
    steps: list[Step]
    start_pose: tuple[float, float, float, float]  # left sole, first stance
    rear: tuple[float, float, float, float]  # the right foot before the first step
    rejected: int = 0  # candidate footholds refused as unsteppable
    notes: list[str] = field(default_factory=list)


def landing_of(stance, side: str, L: float, turn: float, d: float, rise: float):
    """The swing foot's sole (x, y, z, yaw) after a step from `stance` turning the heading by
    `turn` (as `make_walk_plan` lays it out: a right-foot step is the mirror image of a left
    one turning the other way)."""
    x, y, z, yaw = stance
    c, s = math.cos(turn / 2), math.sin(turn / 2)
    if side == "left":
        lx, ly = L * c + 2 * d * s, L * s - 2 * d * c
    else:
        lx, ly = L * c - 2 * d * s, L * s + 2 * d * c
    cy, sy = math.cos(yaw), math.sin(yaw)
    return (x + cy * lx - sy * ly, y + sy * lx + cy * ly, z + rise, yaw + turn)


@lru_cache(maxsize=8)
def _sole_grid(l_ab: float, l_af: float, l_fw: float) -> tuple[np.ndarray, np.ndarray]:
    """7 x 5 points over the sole in its own frame (x forward, y left), flattened."""
    U, V = np.meshgrid(np.linspace(-l_ab, l_af, 7), np.linspace(-0.5 * l_fw, 0.5 * l_fw, 5))
    return U.ravel(), V.ravel()


def sole_ok(ground: WalkGround, foot, pose, tol: float) -> str:
    """'' when the whole sole at `pose` (x, y, z, yaw) rests on steppable ground, else why."""
    x, y, _, yaw = pose
    U, V = _sole_grid(foot.l_ab, foot.l_af, foot.l_fw)
    c, s = math.cos(yaw), math.sin(yaw)
    pts = np.column_stack([x + c * U - s * V, y + s * U + c * V])
    sx, sy = ground.extent
    if (pts < 0).any() or (pts[:, 0] > sx).any() or (pts[:, 1] > sy).any():
        return "off the terrain"
    if ground.obstacle[ground.cells(pts)].any():
        return "on an obstacle"
    h = ground.height(pts)
    A = np.column_stack([pts - pts.mean(axis=0), np.ones(len(pts))])
    coef, *_ = np.linalg.lstsq(A, h, rcond=None)
    off = float(np.abs(A @ coef - h).max())
    if off > tol:
        return f"ground {off * 1e3:.0f} mm off the sole's plane"
    return ""


def plan_footsteps(ground: WalkGround, config, path: np.ndarray) -> FootstepPlan:
    """Footsteps from the start along `path` to within `footsteps.goal_tol` of the goal."""
    fs, foot = config.footsteps, config.robot.foot
    d = 0.5 * (config.gait.foot_spacing or config.robot.hip_width)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    heading = math.atan2(
        path[min(5, len(path) - 1), 1] - path[0, 1], path[min(5, len(path) - 1), 0] - path[0, 0]
    )
    c, s = math.cos(heading), math.sin(heading)
    sx, sy = config.start
    left = (sx - s * d, sy + c * d)
    z0 = float(ground.height(np.array([left]))[0])
    stance = (left[0], left[1], z0, heading)
    rear_xy = (sx + s * d - c * fs.step_length, sy - c * d - s * fs.step_length)
    rear = (rear_xy[0], rear_xy[1], float(ground.height(np.array([rear_xy]))[0]), heading)
    goal = np.asarray(config.goal, float)
    steps: list[Step] = []
    last_L = fs.step_length
    rejected = 0
    for k in range(fs.max_steps):
        side = "left" if k % 2 == 0 else "right"
        centre = np.array(stance[:2]) + (d if side == "left" else -d) * np.array(
            [math.sin(stance[3]), -math.cos(stance[3])]
        )
        if np.linalg.norm(centre - goal) <= fs.goal_tol:
            break
        i = int(np.argmin(np.linalg.norm(path - centre, axis=1)))
        j = int(np.searchsorted(arc, arc[i] + fs.lookahead))
        target = path[min(j, len(path) - 1)]
        want = math.atan2(target[1] - centre[1], target[0] - centre[0]) - stance[3]
        want = (want + math.pi) % (2 * math.pi) - math.pi
        remaining = float(np.linalg.norm(goal - centre))
        nominal = min(fs.step_length, max(fs.min_step, remaining))
        lo, hi = fs.min_step, fs.max_step
        # within max_change of the last step first (nearest the nominal), then the rest of
        # the reach (a crack to step over needs a long step)
        lengths = sorted(
            np.arange(lo, hi + 1e-9, 0.01),
            key=lambda L_: (abs(L_ - last_L) > fs.max_change + 1e-9, abs(L_ - nominal), L_),
        )
        if fs.choose == "path":
            candidates = _nearest_path_first(
                stance, side, lengths, last_L, nominal, d, path, arc, ground, config
            )
        else:
            aim = float(np.clip(want, -fs.max_turn, fs.max_turn))
            turns = list(dict.fromkeys([aim, 0.0, 0.5 * aim, fs.max_turn, -fs.max_turn]))
            candidates = [(float(L), t) for L in lengths for t in turns]
        # the long-step turn limit and the swing travel first; then the turn limit alone;
        # where no step keeps it, any within max_turn
        held = [c for c in candidates if abs(c[1]) <= turn_limit(fs, c[0], last_L) + 1e-12]
        short = [c for c in held if travel_ok(fs, c[0], last_L)]
        order = short + [c for c in held if c not in short]
        chosen, why_first = None, ""
        for L, turn in order + [c for c in candidates if c not in held]:
            land = landing_of(stance, side, L, turn, d, 0.0)
            z = float(ground.height(np.array([land[:2]]))[0])
            rise = z - stance[2]
            flat = abs(rise) <= fs.flat_tol
            if not flat and turn != 0.0:
                continue  # the gait turns on flat ground only
            land = (land[0], land[1], z, land[3])
            why = sole_ok(ground, foot, land, fs.sole_tol)
            if why:
                rejected += 1
                why_first = why_first or f"{L:.2f} m: {why}"
                continue
            chosen = Step(
                index=k,
                side=side,
                stance=stance,
                landing=land,
                length=float(L),
                turn=float(turn),
                rise=float(rise if not flat else 0.0),
                terrain="flat" if flat else "slope",
            )
            break
        if chosen is None:
            raise PlanningError(
                f"step {k}: no steppable foothold within reach of ({stance[0]:.2f}, "
                f"{stance[1]:.2f}) (lengths {lo:.2f}..{hi:.2f} m; {why_first})"
            )
        steps.append(chosen)
        last_L = chosen.length
        stance = chosen.landing
    else:
        raise PlanningError(
            f"the goal is not reached in {fs.max_steps} steps (footsteps.max_steps)"
        )
    return FootstepPlan(
        path=path,
        steps=steps,
        start_pose=steps[0].stance if steps else stance,
        rear=rear,
        rejected=rejected,
    )


def distance_to_path(path: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (n, 2) to the polyline `path` (k, 2)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.einsum("nkc,kc->nk", pts[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kc,kc->k", ab, ab), 1e-18
    )
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(pts[:, None, :] - foot, axis=2).min(axis=1)


def path_deviation(path: np.ndarray, feet: np.ndarray, name: str) -> dict[str, float | None]:
    """How far the points between consecutive footholds (x-y, in walking order) lie from the
    path: `{name}_deviation_mean` and `_max` (m), None with fewer than two feet."""
    feet = np.asarray(feet, float).reshape(-1, 2)
    if len(feet) < 2:
        return {f"{name}_deviation_mean": None, f"{name}_deviation_max": None}
    d = distance_to_path(np.asarray(path, float), 0.5 * (feet[1:] + feet[:-1]))
    return {f"{name}_deviation_mean": float(d.mean()), f"{name}_deviation_max": float(d.max())}


#: turns tried per step by `footsteps.choose: path` (evenly over [-max_turn, max_turn])
PATH_TURNS = 13
#: m of midpoint distance worth one rad of heading error, and one m of length change
HEADING_WEIGHT = 0.1
LENGTH_WEIGHT = 0.2


def turn_limit(fs, L: float, last_L: float) -> float:
    """The most turn (rad) of a step of length L after one of `last_L`: `max_turn`, falling
    linearly to 0 as the longer of the two exceeds the nominal length by `long_turn` (m;
    None: no fall); the planner keeps it where any steppable step does. Why: on biped_ditch
    the step after the 0.27 m step over the crack, 0.21 m turning 0.2 rad, landed 0.19 m
    and 0.27 rad off and the walker fell; long steps walk straight."""
    if fs.long_turn is None:
        return fs.max_turn
    over = max(L, last_L) - fs.step_length
    return fs.max_turn * float(np.clip(1.0 - over / fs.long_turn, 0.0, 1.0))


def travel_ok(fs, L: float, last_L: float) -> bool:
    """Whether the swing foot of a step of length L after one of `last_L` travels (from one
    step behind the stance foot to L ahead of it) at most `max_travel` (None: always). Why:
    on biped_ditch the step after the long step over the crack, 0.17 m after 0.23 m, swung
    its foot 0.40 m (the nominal walk swings 0.32 m), landed 7-8 cm off and the walker fell
    a step later. Measured: at 0.34 m there (0.11 m after 0.23 m) that step still lands
    10-14 cm short (its swing foot touches down 0.2 s early) and the walk falls as before,
    so the ditch scenarios leave it off."""
    return fs.max_travel is None or L + last_L <= fs.max_travel + 1e-9


def _nearest_path_first(stance, side, lengths, last_L, nominal, d, path, arc, ground, config):
    """Every (length, turn) of the step, in the order `footsteps.choose: path` tries them:
    first those within `max_change` of the last length, each group by the point between the
    two feet after the step, its distance to the path, plus `HEADING_WEIGHT` times the heading
    error against the path `lookahead` further on from there, plus `LENGTH_WEIGHT` times the
    length's distance from the nominal one; steps that do not move that point forward along
    the path come last. Why: aiming at a point ahead cuts the path's bends (the aim rule's
    midpoints lie 0.14-0.17 m off the path on average on biped_ditch and biped_rough); this
    keeps the walker on it and shortens steps where it bends more than the turn limit
    follows at full length."""
    fs = config.footsteps
    turns = np.linspace(-fs.max_turn, fs.max_turn, PATH_TURNS)
    grid = [(float(L), float(t)) for L in lengths for t in turns]
    lands = np.array([landing_of(stance, side, L, t, d, 0.0) for L, t in grid])
    mids = 0.5 * (lands[:, :2] + np.asarray(stance[:2]))
    here = _arc_of(path, arc, 0.5 * (np.asarray(stance[:2]) + _other_foot(stance, side, d)))
    s_mid = _arc_of(path, arc, mids)
    ahead = np.clip(s_mid + fs.lookahead, 0.0, arc[-1])
    tx, ty = np.interp(ahead, arc, path[:, 0]), np.interp(ahead, arc, path[:, 1])
    want = np.arctan2(ty - mids[:, 1], tx - mids[:, 0])
    err = np.abs((lands[:, 3] - want + np.pi) % (2 * np.pi) - np.pi)
    L = np.array([g[0] for g in grid])
    cost = distance_to_path(path, mids) + HEADING_WEIGHT * err + LENGTH_WEIGHT * np.abs(L - nominal)
    far = np.abs(L - last_L) > fs.max_change + 1e-9
    back = s_mid <= here + 1e-6
    order = np.lexsort((cost, far, back))
    return [grid[i] for i in order]


def _other_foot(stance, side: str, d: float) -> np.ndarray:
    """The x-y of the foot beside the stance foot in a standing pose (2d to its side)."""
    x, y, _, yaw = stance
    s = -1.0 if side == "left" else 1.0  # the right foot is to the left foot's right
    return np.array([x - s * 2 * d * math.sin(yaw), y + s * 2 * d * math.cos(yaw)])


def _arc_of(path: np.ndarray, arc: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Arc length (m) along the path of each point's nearest path point (segment-wise)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    a, ab = path[:-1], np.diff(path, axis=0)
    t = np.einsum("nkc,kc->nk", pts[:, None, :] - a[None], ab) / np.maximum(
        np.einsum("kc,kc->k", ab, ab), 1e-18
    )
    t = np.clip(t, 0.0, 1.0)
    foot = a[None] + t[..., None] * ab[None]
    j = np.argmin(np.linalg.norm(pts[:, None, :] - foot, axis=2), axis=1)
    seg = np.linalg.norm(ab, axis=1)
    return arc[j] + t[np.arange(len(pts)), j] * seg[j]
