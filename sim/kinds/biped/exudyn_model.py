"""The optimised step walked for several steps in Exudyn.

The robot is one floating-base `KinematicTree` (Px, Py, Pz, Rz, Ry, Rx, then the 14 joints of
`sim.kinds.biped.model`, the same description the optimiser used); each foot carries four
contact spheres at its sole's corners in a `GeneralContact` with the ground (flat, slope or
stairs as triangles). The joints follow the plan with the tree's own PD (`jointPControlVector`,
`jointDControlVector`) and the planned torques as feed-forward (`jointForceVector`); the
offsets are set once per control step by `controller(step, t, obs) -> action` (default: the
plan), so an external agent can drive the robot in lock step. Integration: explicit (Euler or
RK44) with small steps, so Exudyn does the work and Python only runs at control instants.

Measured per control step: base pose, joint angles, link points, centre of mass, the centre
of pressure of the contact spheres (normal forces from their penetration, the contact law of
`GeneralContact`: stiffnesses and dampings of sphere and triangle in series) against the
planned ZMP, contact forces per foot, and the torques the joints applied (PD + feed-forward)
against the plan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from sim.core import interrupt
from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import energy as we
from sim.kinds.biped import gait
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.config import BipedConfig, SlopeTerrain, StairsTerrain
from sim.kinds.biped.model import (
    JOINTS,
    LEFT_FOOT_LINK,
    N_JOINTS,
    RIGHT_FOOT_LINK,
    BipedModel,
    build_model,
)

Controller = Callable[[int, float, dict[str, Any]], dict[str, Any]]
N_BASE = 6
BASE_TYPES = ("PrismaticX", "PrismaticY", "PrismaticZ", "RevoluteZ", "RevoluteY", "RevoluteX")
AXIS_TYPES = ("RevoluteX", "RevoluteY", "RevoluteZ")
FEET = {"left": LEFT_FOOT_LINK, "right": RIGHT_FOOT_LINK}


# -- the plan over several steps --------------------------------------------------------------
@dataclass
class Plan:
    """The planned walk sampled at the control instants (world frame)."""

    t: np.ndarray
    q: np.ndarray  # (n, 14)
    qd: np.ndarray
    tau: np.ndarray
    zmp: np.ndarray  # (n, 3)
    pelvis: np.ndarray  # (n, 3)
    pelvis_yaw: np.ndarray
    com: np.ndarray
    stance: np.ndarray  # (n,) 0 left, 1 right foot in stance
    stance_sole: np.ndarray  # (n, 3) the stance foot's sole point
    stance_yaw: np.ndarray  # (n,)
    footholds: list[dict[str, Any]]  # every foot placement: side, sole point, yaw
    pelvis_v0: np.ndarray  # initial pelvis velocity
    yaw_rate0: float


def _swap(q: np.ndarray) -> np.ndarray:
    """Joint vector of the mirror image (left and right legs swap, torso roll flips)."""
    out = np.concatenate([q[..., 6:12], q[..., 0:6], q[..., 12:14]], axis=-1)
    out[..., 13] = -out[..., 13]
    return out


def make_plan(config: BipedConfig, P: np.ndarray, steps: int, dt: float) -> Plan:
    """`steps` steps of gait P laid end to end: even steps on the left foot, odd steps the
    mirror image on the right (turning: the mirror of the step turning the other way, so the
    heading advances by the turn every step)."""
    T = config.gait.step_time
    setups = {1.0: gait.make_setup(config)}
    if config.gait.turn != 0.0:
        turned = config.model_copy(
            update={"gait": config.gait.model_copy(update={"turn": -config.gait.turn})}
        )
        setups[-1.0] = gait.make_setup(turned)
    n_per = round(T / dt)
    local_t = np.arange(n_per) * dt
    origin, heading = np.zeros(3), 0.0
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "q", "qd", "tau", "zmp")}
    parts |= {"pelvis": [], "yaw": [], "com": [], "stance": [], "sole": [], "sole_yaw": []}
    first = setups[1.0]
    footholds = [
        {"side": "right", "sole": first.lift_off.sole.tolist(), "yaw": -config.gait.turn},
        {"side": "left", "sole": [0.0, 0.0, 0.0], "yaw": 0.0},
    ]
    v0, yaw_rate0 = np.zeros(3), 0.0
    evaluated: dict[int, dict[str, Any]] = {}  # every step walks one of the (two) setups
    for k in range(steps):
        mirrored = k % 2 == 1
        s = setups[-1.0] if (mirrored and -1.0 in setups) else setups[1.0]
        if id(s) not in evaluated:
            evaluated[id(s)] = gait.evaluate_at(s, P, local_t)
        ev = evaluated[id(s)]
        c, sn = math.cos(heading), math.sin(heading)
        rz = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        m = np.diag([1.0, -1.0, 1.0]) if mirrored else np.eye(3)
        frame = rz @ m

        def world(points: np.ndarray, frame=frame, origin=origin) -> np.ndarray:
            return origin + points @ frame.T

        sign = -1.0 if mirrored else 1.0
        q, qd, tau = ev["q"], ev["qd"], ev["tau"]
        if mirrored:
            q, qd, tau = _swap(q), _swap(qd), _swap(tau)
        parts["t"].append(k * T + local_t)
        parts["q"].append(q)
        parts["qd"].append(qd)
        parts["tau"].append(tau)
        parts["zmp"].append(world(ev["zmp_world"]))
        parts["pelvis"].append(world(ev["pelvis"]))
        parts["yaw"].append(heading + sign * ev["pelvis_yaw"])
        parts["com"].append(world(ev["com"]))
        parts["stance"].append(np.full(n_per, 1 if mirrored else 0))
        parts["sole"].append(np.tile(origin, (n_per, 1)))
        parts["sole_yaw"].append(np.full(n_per, heading))
        if k == 0:
            pel = gait.pelvis(sp.NP, s, [np.float64(v) for v in P], 0, 0.0)
            v0 = np.asarray(pel.v, float)
            yaw_rate0 = float(pel.w[2])
        landing = world(s.landing.sole[None])[0]
        land_yaw = heading + sign * s.turn
        footholds.append(
            {"side": "left" if mirrored else "right", "sole": landing.tolist(), "yaw": land_yaw}
        )
        origin, heading = landing, heading + sign * s.turn
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return Plan(
        t=cat["t"],
        q=cat["q"],
        qd=cat["qd"],
        tau=cat["tau"],
        zmp=cat["zmp"],
        pelvis=cat["pelvis"],
        pelvis_yaw=cat["yaw"],
        com=cat["com"],
        stance=cat["stance"].astype(int),
        stance_sole=cat["sole"],
        stance_yaw=cat["sole_yaw"],
        footholds=footholds,
        pelvis_v0=v0,
        yaw_rate0=yaw_rate0,
    )


def make_walk_plan(
    configs: list[BipedConfig],
    Ps: list[np.ndarray],
    dt: float,
    origin: np.ndarray,
    heading: float,
) -> Plan:
    """Steps of different gaits laid end to end (the footstep planner's), step k with its
    own config (length, turn, slope) and P; even steps on the left foot, odd ones mirrored,
    from the left sole at `origin` facing `heading`. Where two steps meet, the joints'
    jump between the end of one plan and the start of the next is blended out over the
    next step's first half (a smoothstep of the difference: the feet stay where they are,
    the pelvis moves from one plan to the other), and so are the jumps of their rates (the
    angles follow, continuous in angle and rate). The feed-forward torques are not blended:
    they jump at every step change, steady walking too, where the double-support load moves
    to the other foot, and blending that jump into the next step put the walked CoP 35 mm
    further from the planned ZMP (43 against 8 mm on a straight walk)."""
    T = configs[0].gait.step_time
    n_per = round(T / dt)
    local_t = np.arange(n_per) * dt
    origin = np.asarray(origin, float).copy()
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "q", "qd", "tau", "zmp")}
    parts |= {"pelvis": [], "yaw": [], "com": [], "stance": [], "sole": [], "sole_yaw": []}
    footholds: list[dict[str, Any]] = []
    v0, yaw_rate0 = np.zeros(3), 0.0
    q_end_prev: np.ndarray | None = None
    blend = np.clip(local_t / (0.5 * T), 0.0, 1.0)
    fade = 1.0 - blend * blend * (3 - 2 * blend)
    dfade = -6 * blend * (1 - blend) / (0.5 * T) * (local_t < 0.5 * T)
    # a rate jump: t (1 - t/tau)^2 starts with slope 1 and ends flat at 0 after tau = T/2
    tau_b = 0.5 * T
    ease = local_t * (1 - blend) ** 2
    dease = ((1 - blend) ** 2 - 2 * blend * (1 - blend)) * (local_t < tau_b)
    qd_end_prev = np.zeros(N_JOINTS)
    for k, (config, P) in enumerate(zip(configs, Ps, strict=True)):
        P = np.asarray(P, float)
        mirrored = k % 2 == 1
        s = gait.make_setup(config)
        ev = gait.evaluate_at(s, P, np.append(local_t, T))
        c, sn = math.cos(heading), math.sin(heading)
        rz = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
        m = np.diag([1.0, -1.0, 1.0]) if mirrored else np.eye(3)
        frame = rz @ m

        def world(points: np.ndarray, frame=frame, origin=origin) -> np.ndarray:
            return origin + points @ frame.T

        sign = -1.0 if mirrored else 1.0
        q, qd, tau = ev["q"], ev["qd"], ev["tau"]
        if mirrored:
            q, qd, tau = _swap(q), _swap(qd), _swap(tau)
        q, qd, tau = q.copy(), qd.copy(), tau.copy()
        if q_end_prev is not None:
            jump, rate_jump = q_end_prev - q[0], qd_end_prev - qd[0]
            q[:-1] += fade[:, None] * jump + ease[:, None] * rate_jump
            qd[:-1] += dfade[:, None] * jump + dease[:, None] * rate_jump
        q_end_prev, qd_end_prev = q[-1], qd[-1]
        if k == 0:
            lift = world(s.lift_off.sole[None])[0]
            footholds += [
                {"side": "right", "sole": lift.tolist(), "yaw": heading - sign * s.turn},
                {"side": "left", "sole": origin.tolist(), "yaw": heading},
            ]
            pel = gait.pelvis(sp.NP, s, [np.float64(v) for v in P], 0, 0.0)
            v0 = frame @ np.asarray(pel.v, float)
            yaw_rate0 = float(sign * pel.w[2])
        parts["t"].append(k * T + local_t)
        parts["q"].append(q[:-1])
        parts["qd"].append(qd[:-1])
        parts["tau"].append(tau[:-1])
        parts["zmp"].append(world(ev["zmp_world"][:-1]))
        parts["pelvis"].append(world(ev["pelvis"][:-1]))
        parts["yaw"].append(heading + sign * ev["pelvis_yaw"][:-1])
        parts["com"].append(world(ev["com"][:-1]))
        parts["stance"].append(np.full(n_per, 1 if mirrored else 0))
        parts["sole"].append(np.tile(origin, (n_per, 1)))
        parts["sole_yaw"].append(np.full(n_per, heading))
        landing = world(s.landing.sole[None])[0]
        land_yaw = heading + sign * s.turn
        footholds.append(
            {"side": "left" if mirrored else "right", "sole": landing.tolist(), "yaw": land_yaw}
        )
        origin, heading = landing, land_yaw
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    return Plan(
        t=cat["t"],
        q=cat["q"],
        qd=cat["qd"],
        tau=cat["tau"],
        zmp=cat["zmp"],
        pelvis=cat["pelvis"],
        pelvis_yaw=cat["yaw"],
        com=cat["com"],
        stance=cat["stance"].astype(int),
        stance_sole=cat["sole"],
        stance_yaw=cat["sole_yaw"],
        footholds=footholds,
        pelvis_v0=v0,
        yaw_rate0=yaw_rate0,
    )


# -- ground -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Ground:
    """The terrain as triangles, and its height (for penetrations)."""

    points: np.ndarray
    triangles: np.ndarray
    kind: str
    slope: float = 0.0
    tread: float = 1.0
    rise: float = 0.0
    offset: float = 0.0

    def contact(self, c: np.ndarray, r: float) -> tuple[float, np.ndarray]:
        """Penetration of a sphere (centre c, radius r) into the ground and the ground's
        outward normal there (x-z profile: the plane, or the treads and risers)."""
        pen, normal = self.contacts(np.asarray(c, float)[None, :], r)
        return float(pen[0]), normal[0]

    def contacts(self, c: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        """`contact` for many sphere centres (k, 3) at once: penetrations (k,), normals."""
        c = np.asarray(c, float)
        if self.kind != "stairs":
            n = np.array([-math.sin(self.slope), 0.0, math.cos(self.slope)])
            pen = r - (c[:, 2] - c[:, 0] * math.tan(self.slope)) * n[2]
            return pen, np.broadcast_to(n, c.shape).copy()
        up = np.array([0.0, 0.0, 1.0])
        k = np.floor((c[:, 0] - self.offset) / self.tread + 0.5)
        best = np.full(len(c), -np.inf)
        normal = np.broadcast_to(up, c.shape).copy()
        for dj in (-1, 0, 1):  # this tread and its neighbours: top faces and end corners
            j = k + dj
            x0 = (j - 0.5) * self.tread + self.offset
            x1 = x0 + self.tread
            z = j * self.rise
            d = np.column_stack([c[:, 0] - np.clip(c[:, 0], x0, x1), 0 * z, c[:, 2] - z])
            dist = np.hypot(d[:, 0], d[:, 2])
            inside = (x0 <= c[:, 0]) & (c[:, 0] <= x1) & (c[:, 2] < z)  # below the top
            dist = np.where(inside, c[:, 2] - z, dist)
            length = np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]
            nrm = np.where((dist > 0)[:, None], d / length, up)
            pen = r - dist
            better = pen > best
            best = np.where(better, pen, best)
            normal = np.where(better[:, None], nrm, normal)
        return best, normal

    def height_at(self, x: float, y: float) -> float:
        """Ground height under (x, y)."""
        return float(self.height(np.asarray(x)))

    def height(self, x: np.ndarray) -> np.ndarray:
        if self.kind == "stairs":
            return self.rise * np.floor((np.asarray(x) - self.offset) / self.tread + 0.5)
        return np.asarray(x) * math.tan(self.slope)


@dataclass(frozen=True)
class MeshGround:
    """A heightmap as triangles (`sim.core.heightmap.Mesh`): penetration along the local
    normal of the piecewise-linear surface, the interface of `Ground`."""

    mesh: Any
    kind: str = "mesh"

    @property
    def points(self) -> np.ndarray:
        return self.mesh.points

    @property
    def triangles(self) -> np.ndarray:
        return self.mesh.triangles

    def contact(self, c: np.ndarray, r: float) -> tuple[float, np.ndarray]:
        pen, n = self.contacts(np.asarray(c, float)[None, :], r)
        return float(pen[0]), n[0]

    def contacts(self, c: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
        c = np.asarray(c, float)
        h, n = self.mesh.height(c[:, :2])
        return r - (c[:, 2] - h) * n[:, 2], n

    def height_at(self, x: float, y: float) -> float:
        return float(self.mesh.height(np.array([[x, y]], float))[0][0])


def make_ground(config: BipedConfig, steps: int) -> Ground:
    L, t = config.gait.step_length, config.terrain
    reach = (steps + 3) * L + 1.0
    if isinstance(t, StairsTerrain):
        off = gait.tread_offset(config)
        pts, tris = [], []
        w = 2.0
        for k in range(-3, steps + 3):
            x0, x1, z = (k - 0.5) * L + off, (k + 0.5) * L + off, k * t.height
            b = len(pts)
            pts += [[x0, -w, z], [x1, -w, z], [x1, w, z], [x0, w, z]]
            tris += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
            # the riser from this tread to the next (faces the walker going up)
            z1 = (k + 1) * t.height
            b = len(pts)
            lo, hi = min(z, z1), max(z, z1)
            pts += [[x1, -w, lo], [x1, w, lo], [x1, w, hi], [x1, -w, hi]]
            if t.height >= 0:
                tris += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
            else:
                tris += [[b, b + 2, b + 1], [b, b + 3, b + 2]]
        return Ground(np.array(pts, float), np.array(tris, int), "stairs", 0.0, L, t.height, off)
    slope = t.angle if isinstance(t, SlopeTerrain) else 0.0
    x0, x1, w = -2.0, reach, reach
    h = math.tan(slope)
    pts = np.array([[x0, -w, x0 * h], [x1, -w, x1 * h], [x1, w, x1 * h], [x0, w, x0 * h]])
    return Ground(pts, np.array([[0, 1, 2], [0, 2, 3]]), "slope" if slope else "flat", slope)


class TerrainTop:
    """The highest ground point over an x-y box, from the terrain's triangles (conservative:
    each triangle meeting the box counts with its plane's highest value over the box, a
    vertical one with its highest corner). What decides that a foot cannot touch the ground."""

    #: boxes up to this many grid vertices a side are looked up on the grid of a heightmap
    GRID_WINDOW = 6

    def __init__(self, points: np.ndarray, triangles: np.ndarray, grid: Any = None):
        """`grid`: (xs, ys) when the triangles are a heightmap's (`sim.core.heightmap.Mesh`,
        vertices row by row): then a box's highest point is its grid vertices' highest, found
        without a pass over every triangle."""
        self.grid = None
        if grid is not None:
            xs, ys = (np.asarray(a, float) for a in grid)
            self.grid = (xs, ys, np.asarray(points, float)[:, 2].reshape(len(ys), len(xs)))
        tri = np.asarray(points, float)[np.asarray(triangles, int)]  # (m, 3 corners, 3)
        self.lo, self.hi = tri[:, :, :2].min(axis=1), tri[:, :, :2].max(axis=1)
        self.zmax = tri[:, :, 2].max(axis=1)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        self.steep = np.abs(n[:, 2]) < 1e-9 * np.maximum(np.linalg.norm(n, axis=1), 1e-300)
        nz = np.where(self.steep, 1.0, n[:, 2])
        self.gx, self.gy = -n[:, 0] / nz, -n[:, 1] / nz  # z = z0 + gx (x - x0) + gy (y - y0)
        self.origin = tri[:, 0]
        self.lowest = float(tri[:, :, 2].min())

    def highest(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | float:
        """Highest ground over the box [lo, hi] (x-y), or over each of the boxes (k, 2);
        -inf where no triangle meets it."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if lo.ndim == 1:
            return float(self.highest(lo[None], hi[None])[0])
        if self.grid is not None:
            return self._on_grid(lo, hi)
        return self._over_triangles(lo, hi)

    def _on_grid(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """The highest vertex of the grid cells that meet each box (the surface is linear on
        each cell's two triangles, so it is no higher); larger boxes over the triangles."""
        xs, ys, z = self.grid
        i0 = np.clip(np.searchsorted(xs, lo[:, 0], side="right") - 1, 0, len(xs) - 1)
        i1 = np.clip(np.searchsorted(xs, hi[:, 0], side="left"), 0, len(xs) - 1)
        j0 = np.clip(np.searchsorted(ys, lo[:, 1], side="right") - 1, 0, len(ys) - 1)
        j1 = np.clip(np.searchsorted(ys, hi[:, 1], side="left"), 0, len(ys) - 1)
        k = np.arange(self.GRID_WINDOW)
        ii, jj = i0[:, None] + k, j0[:, None] + k  # (boxes, K)
        inside = (ii[:, None, :] <= i1[:, None, None]) & (jj[:, :, None] <= j1[:, None, None])
        zz = z[np.minimum(jj, len(ys) - 1)[:, :, None], np.minimum(ii, len(xs) - 1)[:, None, :]]
        out = np.where(inside, zz, -np.inf).max(axis=(1, 2))
        off = (hi[:, 0] < xs[0]) | (lo[:, 0] > xs[-1]) | (hi[:, 1] < ys[0]) | (lo[:, 1] > ys[-1])
        out[off] = -np.inf
        big = ~off & ((i1 - i0 >= self.GRID_WINDOW) | (j1 - j0 >= self.GRID_WINDOW))
        if big.any():
            out[big] = self._over_triangles(lo[big], hi[big])
        return out

    def _over_triangles(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        a = np.maximum(self.lo[:, None], lo[None])  # (triangles, boxes, 2)
        b = np.minimum(self.hi[:, None], hi[None])
        hit = np.all(a <= b, axis=2)
        gx, gy, o = self.gx[:, None], self.gy[:, None], self.origin[:, None]
        x = np.where(gx > 0, b[..., 0], a[..., 0])
        y = np.where(gy > 0, b[..., 1], a[..., 1])
        z = o[..., 2] + gx * (x - o[..., 0]) + gy * (y - o[..., 1])
        zmax = self.zmax[:, None]
        z = np.where(self.steep[:, None], zmax, np.minimum(z, zmax))
        return np.where(hit, z, -np.inf).max(axis=0)


#: clearance (m) a foot keeps from the ground, beyond its reach in a control step, to be parked
PARK_MARGIN = 0.003


def parked_feet(
    top: TerrainTop, centres: np.ndarray, velocities: np.ndarray, radius: float, dt: float
) -> list[bool]:
    """Per foot (spheres (8, 3), left foot first): can it not touch the ground within the next
    `dt`? Each sphere's bottom stays above the highest ground under it by `PARK_MARGIN` and
    twice the way down its present sinking speed takes it; under it is the box it sweeps at
    twice its present speed."""
    bottom = centres[:, 2] - radius
    near = bottom < PARK_MARGIN + top.lowest  # near the lowest ground: not parked anyway
    sweep = PARK_MARGIN + 2.0 * np.linalg.norm(velocities[:, :2], axis=1) * dt
    drop = PARK_MARGIN + 2.0 * np.maximum(0.0, -velocities[:, 2]) * dt
    clear = np.zeros(len(centres), bool)
    if not near.all():
        reach = (radius + sweep)[:, None]
        ground = top.highest(centres[:, :2] - reach, centres[:, :2] + reach)
        clear = ~near & (bottom - drop > ground)
    return [bool(clear[4 * f : 4 * f + 4].all()) for f in range(2)]


# -- the Exudyn model ---------------------------------------------------------------------------
def mass_matrix(model: BipedModel, q: np.ndarray) -> np.ndarray:
    """Generalised mass matrix of the floating robot (pelvis linear and angular acceleration,
    then the 14 joints) at joint angles q, pelvis upright: columns of Newton-Euler with unit
    accelerations, no gravity, at rest."""
    n = N_BASE + N_JOINTS
    M = np.zeros((n, n))
    zero = [0.0] * N_JOINTS
    for c in range(n):
        e = np.zeros(n)
        e[c] = 1.0
        dyn = dy.rnea(
            sp.NP,
            model,
            sp.I3,
            sp.ZERO,
            tuple(e[0:3]),
            tuple(e[3:6]),
            list(q),
            zero,
            list(e[N_BASE:]),
            gravity=sp.ZERO,
        )
        M[:, c] = np.concatenate([dyn.f0, dyn.n0, dyn.tau])
    return 0.5 * (M + M.T)


def joint_gains(
    model: BipedModel, q: np.ndarray, bandwidth: float, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """PD gains per joint: stiffness for `bandwidth` with the whole robot hanging on the joint
    (a stance ankle), damping for a damping ratio of 0.7 on that, both capped so that explicit
    RK44 with step h stays stable on the joint's own effective inertia with the rest of the
    floating robot free (1 / (M^-1)_jj), where the lightest links are."""
    Minv = np.linalg.inv(mass_matrix(model, q))
    own = 1.0 / np.diag(Minv)[N_BASE:]
    body = model.mass * (model.thigh + model.shank) ** 2
    stiff = np.minimum(0.25 * body * bandwidth**2, 0.25 * own / h**2)
    damp = np.minimum(2 * 0.7 * np.sqrt(stiff * 0.25 * body), 0.5 * own / h)
    return stiff, damp


@dataclass
class World:
    mbs: Any
    sc: Any
    tree: int
    node: int
    spheres: dict[str, list[int]]  # marker numbers per foot
    ground: Ground
    signs: np.ndarray  # Exudyn coordinate = sign * joint angle
    stiffness: np.ndarray
    damping: np.ndarray
    k_eff: float
    d_eff: float
    radius: float
    sensors: we.Sensors | None = None
    push_load: int | None = None  # a force on the pelvis, set while `verify.push` lasts
    contacts: dict[str, Any] = field(default_factory=dict)  # one GeneralContact per foot
    sphere_local: np.ndarray = field(default_factory=lambda: np.zeros((4, 3)))  # on the foot
    top: TerrainTop | None = None


def build_world(
    config: BipedConfig, model: BipedModel, plan: Plan, steps: int, ground: Any = None
) -> World:
    v = config.verify
    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    n = N_BASE + N_JOINTS
    types = [getattr(exu.JointType, t) for t in BASE_TYPES]
    parents = [-1, 0, 1, 2, 3, 4]
    offsets = [[0.0, 0.0, 0.0]] * N_BASE
    masses = [0.0] * (N_BASE - 1)
    inertias = [np.zeros((3, 3))] * (N_BASE - 1)
    coms = [[0.0, 0.0, 0.0]] * (N_BASE - 1)
    pelvis = model.links[0]
    masses.append(pelvis.mass)
    inertias.append(np.diag(pelvis.inertia))
    coms.append(list(pelvis.com))
    signs = np.ones(N_JOINTS)
    for i, link in enumerate(model.links[1:], start=1):
        types.append(getattr(exu.JointType, AXIS_TYPES[link.axis]))
        parents.append(N_BASE - 1 + link.parent)
        offsets.append(list(link.offset))
        masses.append(link.mass)
        inertias.append(np.diag(link.inertia))
        coms.append(list(link.com))
        signs[i - 1] = link.sign
    stiff, damp = joint_gains(model, plan.q[0], v.bandwidth, v.step_size)
    base0 = [*plan.pelvis[0], plan.pelvis_yaw[0], 0.0, 0.0]
    q0 = np.concatenate([base0, signs * plan.q[0]])
    v_base = [*plan.pelvis_v0, plan.yaw_rate0, 0.0, 0.0]
    qd0 = np.concatenate([v_base, signs * plan.qd[0]])
    node = mbs.AddNode(
        eii.NodeGenericODE2(
            referenceCoordinates=[0.0] * n,
            initialCoordinates=q0.tolist(),
            initialCoordinates_t=qd0.tolist(),
            numberOfODE2Coordinates=n,
        )
    )
    tree = mbs.AddObject(
        eii.ObjectKinematicTree(
            nodeNumber=node,
            jointTypes=types,
            linkParents=parents,
            jointTransformations=exu.Matrix3DList([np.eye(3)] * n),
            jointOffsets=exu.Vector3DList(offsets),
            linkInertiasCOM=exu.Matrix3DList(inertias),
            linkCOMs=exu.Vector3DList(coms),
            linkMasses=masses,
            gravity=list(dy.GRAVITY),
            jointPControlVector=[0.0] * N_BASE + stiff.tolist(),
            jointDControlVector=[0.0] * N_BASE + damp.tolist(),
            jointPositionOffsetVector=q0.tolist(),
            jointVelocityOffsetVector=qd0.tolist(),
            jointForceVector=[0.0] * N_BASE + (signs * plan.tau[0]).tolist(),
        )
    )
    ground = ground if ground is not None else make_ground(config, steps)
    g_node = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    m_ground = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=g_node))
    lo = ground.points.min(axis=0) - 1.0
    hi = ground.points.max(axis=0) + 1.0
    hi[2] = max(hi[2], lo[2] + 2.0)
    cells = max(1, min(64, int((hi[0] - lo[0]) / 0.25)))
    cells_y = max(4, min(64, int((hi[1] - lo[1]) / 0.25))) if ground.kind == "mesh" else 4
    r = v.sphere_radius
    spheres: dict[str, list[int]] = {}
    contacts: dict[str, Any] = {}
    for side, link in FEET.items():
        # a contact of its own per foot, so that a foot in the air can be switched off
        gc = mbs.AddGeneralContact()
        gc.sphereSphereContact = False
        gc.frictionProportionalZone = v.friction_zone
        gc.SetFrictionPairings(config.terrain.mu * np.eye(1))
        gc.SetSearchTreeBox(pMin=lo, pMax=hi)
        gc.SetSearchTreeCellSize(numberOfCells=[cells, cells_y, 1])
        gc.AddTrianglesRigidBodyBased(
            rigidBodyMarkerIndex=m_ground,
            contactStiffness=v.contact_stiffness,
            contactDamping=v.contact_damping,
            frictionMaterialIndex=0,
            pointList=ground.points.tolist(),
            triangleList=ground.triangles.tolist(),
            staticTriangles=True,
        )
        contacts[side] = gc
        spheres[side] = []
        for corner in model.sole_corners():
            local = (corner + np.array([0.0, 0.0, r])).tolist()
            mk = mbs.AddMarker(
                eii.MarkerKinematicTreeRigid(
                    objectNumber=tree, linkNumber=N_BASE - 1 + link, localPosition=local
                )
            )
            gc.AddSphereWithMarker(
                mk,
                radius=r,
                contactStiffness=v.contact_stiffness,
                contactDamping=v.contact_damping,
                frictionMaterialIndex=0,
            )
            spheres[side].append(mk)
    sensors = we.add_sensors(mbs, node)
    pelvis_marker = mbs.AddMarker(
        eii.MarkerKinematicTreeRigid(
            objectNumber=tree, linkNumber=N_BASE - 1, localPosition=list(model.links[0].com)
        )
    )
    push = mbs.AddLoad(eii.LoadForceVector(markerNumber=pelvis_marker, loadVector=[0.0] * 3))
    mbs.Assemble()
    k = v.contact_stiffness
    return World(
        mbs=mbs,
        sc=sc,
        tree=tree,
        node=node,
        spheres=spheres,
        ground=ground,
        signs=signs,
        stiffness=stiff,
        damping=damp,
        k_eff=0.5 * k,
        d_eff=0.5 * v.contact_damping,
        radius=r,
        sensors=sensors,
        push_load=push,
        contacts=contacts,
        sphere_local=model.sole_corners() + np.array([0.0, 0.0, r]),
        top=TerrainTop(
            ground.points,
            ground.triangles,
            (ground.mesh.xs, ground.mesh.ys) if isinstance(ground, MeshGround) else None,
        ),
    )


# -- controllers ------------------------------------------------------------------------------
class PlannedController:
    """The default controller: the optimised plan, step by step (targets, rates, torques),
    with an ankle strategy against drift: the stance ankle's pitch and roll targets lean the
    robot back by `gain` times the pelvis' measured pitch and roll (plus `rate_gain` times
    their rates), which moves the centre of pressure the way that rights it."""

    def __init__(self, plan: Plan, gain: float = 0.0, rate_gain: float = 0.0):
        self.plan = plan
        self.gain, self.rate_gain = gain, rate_gain

    def __call__(self, step: int, t: float, obs: dict[str, Any]) -> dict[str, Any]:
        k = min(step, len(self.plan.t) - 1)
        q = self.plan.q[k].copy()
        if self.gain or self.rate_gain:
            ypr = obs["base"]["yaw_pitch_roll"]
            rates = obs["base"]["angular_rates"]
            pitch = self.gain * ypr[1] + self.rate_gain * rates[1]
            roll = self.gain * ypr[2] + self.rate_gain * rates[2]
            first = 0 if self.plan.stance[k] == 0 else 6
            side = 1.0 if first == 0 else -1.0
            q[first + 4] += pitch
            q[first + 5] += side * roll
        return {
            "joint_targets": q.tolist(),
            "joint_velocities": self.plan.qd[k].tolist(),
            "joint_torques": self.plan.tau[k].tolist(),
        }


# -- the walk ---------------------------------------------------------------------------------
@dataclass
@dataclass
class WalkResult:
    records: list[dict[str, Any]]
    summary: dict[str, Any]  # deterministic (no wall times): it goes into result.json
    plan: Plan
    footholds: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0  # for benchmarks
    cpu_s: float = 0.0


def _quaternion(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll), (n, 4)."""
    cy, sy = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    cp, spi = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cr, sr = np.cos(0.5 * roll), np.sin(0.5 * roll)
    return np.stack(
        [
            cr * cp * cy + sr * spi * sy,
            sr * cp * cy - cr * spi * sy,
            cr * spi * cy + sr * cp * sy,
            cr * cp * sy - sr * spi * cy,
        ],
        axis=-1,
    )


def _rotation(yaw: Any, pitch: Any, roll: Any) -> sp.Mat:
    """Rz(yaw) Ry(pitch) Rx(roll) as a tuple matrix (entries may be arrays)."""
    r = sp.rot(2, np.cos(yaw), np.sin(yaw))
    r = sp.rotate_about(r, 1, np.cos(pitch), np.sin(pitch))
    return sp.rotate_about(r, 0, np.cos(roll), np.sin(roll))


@dataclass
class _Raw:
    """What the control loop stores per control step (the records are made from it in
    batches, vectorised)."""

    t: list[float] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    ud: list[np.ndarray] = field(default_factory=list)
    spheres: list[np.ndarray] = field(default_factory=list)  # (8, 3) sphere bottoms
    fz: list[np.ndarray] = field(default_factory=list)  # (8,) normal forces
    pen: list[np.ndarray] = field(default_factory=list)  # (8,) penetrations
    action: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)
    parked: list[list[bool]] = field(default_factory=list)  # per foot: its contact off


def walk(
    config: BipedConfig,
    P: np.ndarray,
    controller: Controller | None = None,
    on_records: Callable[[list[dict[str, Any]]], None] | None = None,
    batch: int = 20,
    plan: Plan | None = None,
    ground: Any = None,
) -> WalkResult:
    """Walk `config.verify.steps` steps of gait P (or a given `plan` of that many steps on a
    given `ground`, e.g. `make_walk_plan` on a `MeshGround`); one record per control step,
    handed to `on_records` in batches of `batch` while the simulation runs."""
    v = config.verify
    model = build_model(config)
    dt = v.control_dt
    if plan is None:
        plan = make_plan(config, np.asarray(P, float), v.steps, dt)
    world = build_world(config, model, plan, v.steps, ground)
    ctrl = controller or PlannedController(plan, v.balance_gain, v.balance_rate_gain)
    mbs, h = world.mbs, v.step_size
    n_ctrl = len(plan.t)
    every = max(1, round(dt / h))
    raw = _Raw()
    records: list[dict[str, Any]] = []
    state = {"step": 0, "fell": None, "done": 0}
    p0 = plan.pelvis[0]
    z_fall = v.fall_height * float(p0[2] - world.ground.height_at(p0[0], p0[1]))

    def flush() -> None:
        new = _records(world, model, plan, raw, state["done"], len(raw.t))
        state["done"] = len(raw.t)
        records.extend(new)
        if on_records is not None and new:
            on_records(new)

    def control() -> bool:
        k = state["step"]
        t = k * dt
        u = np.asarray(mbs.GetNodeOutput(world.node, exu.OutputVariableType.Coordinates), float)
        ud = np.asarray(mbs.GetNodeOutput(world.node, exu.OutputVariableType.Coordinates_t), float)
        pts, fz, pen, centres, velocities = _spheres(world)
        height = u[2] - world.ground.height_at(u[0], u[1])
        upright = abs(u[4]) < 0.8 and abs(u[5]) < 0.8
        if state["fell"] is None and (not np.isfinite(u).all() or height < z_fall or not upright):
            state["fell"] = t
        q, qd = world.signs * u[N_BASE:], world.signs * ud[N_BASE:]
        obs = {
            "t": t,
            "joints": {"q": q.tolist(), "qd": qd.tolist()},
            "base": {
                "position": u[:3].tolist(),
                "quaternion": _quaternion(u[3], u[4], u[5]).tolist(),
                "yaw_pitch_roll": u[3:6].tolist(),
                "velocity": ud[:3].tolist(),
                "angular_rates": ud[3:6].tolist(),
            },
            "contacts": {
                side: [0.0, 0.0, float(fz[4 * i : 4 * i + 4].sum())] for i, side in enumerate(FEET)
            },
        }
        if k == 0:  # an external agent learns the gait it is to walk
            obs["gait"] = [float(p) for p in np.asarray(P, float)]
        stop = k >= n_ctrl or state["fell"] is not None
        if v.push is not None and world.push_load is not None:
            on = v.push.at <= t < v.push.at + v.push.duration
            f = v.push.force if on else 0.0
            left = [-math.sin(u[3]) * f, math.cos(u[3]) * f, 0.0]
            mbs.SetLoadParameter(world.push_load, "loadVector", left)
        action = _hold(raw) if stop else ctrl(k, t, obs)
        target, rates, torques = _apply(world, action)
        raw.t.append(t)
        raw.u.append(u)
        raw.ud.append(ud)
        raw.spheres.append(pts)
        raw.fz.append(fz)
        raw.pen.append(pen)
        raw.action.append((target, rates, torques))
        parked = [False, False]
        if v.contact_parking and world.top is not None and world.contacts:
            parked = parked_feet(world.top, centres, velocities, world.radius, dt)
            for side, off in zip(FEET, parked, strict=True):
                world.contacts[side].isActive = not off
        raw.parked.append(parked)
        if len(raw.t) - state["done"] >= batch:
            flush()
        state["step"] = k + 1
        return not stop

    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = 0.5 * h  # every step: the work is summed over them
    n_steps = (n_ctrl + 1) * every
    ss.timeIntegration.numberOfSteps = n_steps
    ss.timeIntegration.endTime = n_steps * h
    ss.timeIntegration.verboseMode = 0
    ss.timeIntegration.explicit.computeEndOfStepAccelerations = False
    ss.show.computationTime = False
    ss.parallel.numberOfThreads = 1
    solver = (
        exu.DynamicSolverType.ExplicitEuler
        if v.integrator == "euler"
        else exu.DynamicSolverType.RK44
    )
    wall, cpu = time.perf_counter(), time.process_time()
    ok = _solve_in_control_steps(mbs, ss, solver, control, every, h, n_ctrl)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    flush()
    summary = _summary(model, plan, config, records, raw, ok, state["fell"])
    summary |= _measured(world, model, config, raw, summary["sim_time"])
    summary |= _walked_steps(config, summary)
    return WalkResult(
        records=records,
        summary=summary,
        plan=plan,
        footholds=plan.footholds,
        wall_s=wall,
        cpu_s=cpu,
    )


def _solve_in_control_steps(
    mbs: Any,
    ss: Any,
    solver_type: Any,
    control: Callable[[], bool],
    every: int,
    h: float,
    n_ctrl: int,
) -> bool:
    """Exudyn's explicit solver one control step (`every` integration steps) at a time,
    `control()` before each (False: stop). A pre-step function would bring Python in at
    every integration step (about 8 % of the walk's time) only to count to `every`.
    Ctrl-C is taken between control steps; returns the solver's success flag."""
    ss.timeIntegration.solverType = solver_type
    solver = exu.MainSolverExplicit()
    ok = True
    with interrupt.deferred():
        solver.InitializeSolver(mbs, ss)
        try:
            for k in range(n_ctrl + 1):
                interrupt.check("simulation")
                if not control():
                    break
                solver.it.endTime = (k + 1) * every * h
                if not solver.SolveSteps(mbs, ss):
                    ok = False
                    break
        finally:
            solver.FinalizeSolver(mbs, ss)
    return ok


def _hold(raw: _Raw) -> dict[str, Any]:
    target, rates, torques = raw.action[-1] if raw.action else (np.zeros(N_JOINTS),) * 3
    return {"joint_targets": target, "joint_velocities": rates, "joint_torques": torques}


def _spheres(world: World) -> tuple[np.ndarray, ...]:
    """Sphere contact points, the vertical part of their normal forces (GeneralContact's
    penalty law: stiffness and damping of sphere and ground in series, as Exudyn does not keep
    contact forces for explicit solvers), penetrations, centres and velocities; left foot
    first."""
    mbs = world.mbs
    ovt = exu.OutputVariableType
    c, vel = [], []
    for side in FEET:  # one marker per foot: its frame and twist give all four spheres
        mk = world.spheres[side][0]
        p0 = np.asarray(mbs.GetMarkerOutput(mk, ovt.Position), float)
        R = np.asarray(mbs.GetMarkerOutput(mk, ovt.RotationMatrix), float).reshape(3, 3)
        v0 = np.asarray(mbs.GetMarkerOutput(mk, ovt.Velocity), float)
        w = np.asarray(mbs.GetMarkerOutput(mk, ovt.AngularVelocity), float)
        arm = (world.sphere_local - world.sphere_local[0]) @ R.T
        c.append(p0 + arm)
        x, y, z = arm[:, 0], arm[:, 1], arm[:, 2]  # w x arm (np.cross costs 10x on 4 rows)
        twist = np.stack([w[1] * z - w[2] * y, w[2] * x - w[0] * z, w[0] * y - w[1] * x], 1)
        vel.append(v0 + twist)
    c, vel = np.concatenate(c), np.concatenate(vel)
    pen, n = world.ground.contacts(c, world.radius)
    pts = c - world.radius * n
    vn = np.einsum("ij,ij->i", vel, n)
    # normal force along n where touching; its vertical part (friction is not seen here)
    fz = np.where(pen > 0, np.maximum(0.0, world.k_eff * pen - world.d_eff * vn) * n[:, 2], 0.0)
    return pts, fz, pen, c, vel


def _apply(world: World, action: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Set the PD offsets and feed-forward; `action` is {"joint_targets": [14], optional
    "joint_velocities", "joint_torques"}, or one agent's such action keyed by its name (the
    shape `bridge.zenoh_cosim.LockStepController` returns)."""
    if "joint_targets" not in action and len(action) == 1:
        action = next(iter(action.values()))
    s = world.signs
    q = np.asarray(action["joint_targets"], float)
    if q.shape != (N_JOINTS,) or not np.all(np.isfinite(q)):
        raise ValueError(f"joint_targets must be {N_JOINTS} finite numbers")
    qd = np.asarray(action.get("joint_velocities", np.zeros(N_JOINTS)), float)
    tau = np.asarray(action.get("joint_torques", np.zeros(N_JOINTS)), float)
    mbs, tree = world.mbs, world.tree
    zero = [0.0] * N_BASE
    mbs.SetObjectParameter(tree, "jointPositionOffsetVector", zero + (s * q).tolist())
    mbs.SetObjectParameter(tree, "jointVelocityOffsetVector", zero + (s * qd).tolist())
    mbs.SetObjectParameter(tree, "jointForceVector", zero + (s * tau).tolist())
    return q, qd, tau


def _foot_frames(model: BipedModel, kin: dy.Kinematics, link: int) -> tuple[np.ndarray, Any]:
    """Sole point under the ankle (n, 3) and yaw (n,) of a foot from link frames."""
    r = kin.R[link]
    ankle = np.stack([np.asarray(c, float) for c in kin.p[link]], axis=-1)
    zaxis = np.stack([np.asarray(r[k][2], float) for k in range(3)], axis=-1)
    sole = ankle - model.ankle_height * zaxis
    yaw = np.arctan2(np.asarray(r[1][0], float), np.asarray(r[0][0], float))
    return sole, yaw


def _local(points: np.ndarray, origin: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """x-y of points in a foot frame (origin, yaw)."""
    d = points[..., :2] - origin[..., :2]
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)


def _records(
    world: World, model: BipedModel, plan: Plan, raw: _Raw, a: int, b: int
) -> list[dict[str, Any]]:
    """Records of control steps a..b-1, vectorised over them."""
    if b <= a:
        return []
    u = np.array(raw.u[a:b])
    ud = np.array(raw.ud[a:b])
    t = np.array(raw.t[a:b])
    q = world.signs * u[:, N_BASE:]
    qd = world.signs * ud[:, N_BASE:]
    kin = _tree_kinematics(world, model, u)
    com = np.stack([np.asarray(c, float) for c in dy.centre_of_mass(model, kin)], axis=-1)
    pts = np.array(raw.spheres[a:b])
    fz = np.array(raw.fz[a:b])
    pen = np.array(raw.pen[a:b])
    total = fz.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cop = np.einsum("ns,nsk->nk", fz, pts) / total[:, None]
    target = np.array([x[0] for x in raw.action[a:b]])
    rates = np.array([x[1] for x in raw.action[a:b]])
    ff = np.array([x[2] for x in raw.action[a:b]])
    torque = ff + world.stiffness * (target - q) + world.damping * (rates - qd)
    kp = np.minimum(np.arange(a, b), len(plan.t) - 1)
    stance = plan.stance[kp]
    soles = {side: _foot_frames(model, kin, link) for side, link in FEET.items()}
    st_sole = np.where(stance[:, None] == 0, soles["left"][0], soles["right"][0])
    st_yaw = np.where(stance == 0, soles["left"][1], soles["right"][1])
    cop_foot = _local(cop, st_sole, st_yaw)
    zmp_foot = _local(plan.zmp[kp], plan.stance_sole[kp], plan.stance_yaw[kp])
    corners = model.sole_corners()
    names = [lk.name for lk in model.links]
    quat = _quaternion(u[:, 3], u[:, 4], u[:, 5])
    out = []
    for i in range(b - a):
        links = {n: [float(kin.p[j][c][i]) for c in range(3)] for j, n in enumerate(names)}
        sole_pts = {}
        for side, link in FEET.items():
            r = np.array([[kin.R[link][r_][c][i] for c in range(3)] for r_ in range(3)])
            ankle = np.array([kin.p[link][c][i] for c in range(3)])
            sole_pts[side] = (ankle + corners @ r.T).tolist()
        ok = total[i] > 1e-6
        out.append(
            {
                "t": float(t[i]),
                "base": {
                    "position": u[i, :3].tolist(),
                    "quaternion": quat[i].tolist(),
                    "yaw_pitch_roll": u[i, 3:6].tolist(),
                },
                "q": q[i].tolist(),
                "qd": qd[i].tolist(),
                "torque": torque[i].tolist(),
                "planned_q": plan.q[kp[i]].tolist(),
                "planned_torque": plan.tau[kp[i]].tolist(),
                "links": links,
                "soles": sole_pts,
                "com": com[i].tolist(),
                "cop": cop[i].tolist() if ok else None,
                "cop_in_foot": cop_foot[i].tolist() if ok else None,
                "zmp_planned": plan.zmp[kp[i]].tolist(),
                "zmp_in_foot": zmp_foot[i].tolist(),
                "contact_force": [0.0, 0.0, float(total[i])],
                "feet": {
                    side: {
                        "force": [0.0, 0.0, float(fz[i, 4 * s : 4 * s + 4].sum())],
                        "penetration": float(pen[i, 4 * s : 4 * s + 4].max()),
                    }
                    for s, side in enumerate(FEET)
                },
                "stance": "left" if stance[i] == 0 else "right",
            }
        )
    return out


def _summary(
    model: BipedModel,
    plan: Plan,
    config: BipedConfig,
    records: list[dict[str, Any]],
    raw: _Raw,
    ok: bool,
    fell: float | None,
) -> dict[str, Any]:
    """Did it fall, CoP against the planned ZMP, torques against the plan, and the physics
    checks: penetration, vertical momentum balance, distance against the plan."""
    m, g = model.mass, 9.81
    t = np.array([r["t"] for r in records])
    com = np.array([r["com"] for r in records])
    fz = np.array([r["contact_force"][2] for r in records])
    dt = config.verify.control_dt
    n = len(records)
    kp = np.minimum(np.arange(n), len(plan.t) - 1)
    cop_err = [
        float(np.linalg.norm(np.subtract(r["cop"][:2], plan.zmp[k, :2])))
        for r, k in zip(records, kp, strict=True)
        if r["cop"] is not None
    ]
    foot_err = [
        float(np.linalg.norm(np.subtract(r["cop_in_foot"], r["zmp_in_foot"])))
        for r in records
        if r["cop_in_foot"] is not None
    ]
    # single support: the swing foot carries less than 2 % of the weight
    single = [
        float(np.linalg.norm(np.subtract(r["cop_in_foot"], r["zmp_in_foot"])))
        for r in records
        if r["cop_in_foot"] is not None
        and r["feet"]["right" if r["stance"] == "left" else "left"]["force"][2] < 0.02 * m * g
    ]
    tq = np.array([r["torque"] for r in records])
    tp = plan.tau[kp]
    q_err = np.abs(np.array([r["q"] for r in records]) - plan.q[kp])
    pelvis = np.array([r["base"]["position"] for r in records])
    # vertical momentum: contact impulse - weight x time = m (vz_end - vz_start)
    span = t[-1] - t[0] if n > 1 else 0.0
    vz = np.gradient(com[:, 2], t) if n > 2 else np.zeros(n)
    impulse = float(np.sum(fz[:-1]) * dt) if n > 1 else 0.0
    momentum_gap = (impulse - m * g * span - m * (vz[-1] - vz[0])) / max(m * g * span, 1e-9)
    sim_time = float(t[-1]) if n else 0.0
    qd = np.array([r["qd"] for r in records])
    work = float(np.sum(np.abs(tq[:-1] * qd[:-1])) * dt) if n > 1 else 0.0
    return {
        "solver_ok": ok,
        "fell": fell is not None,
        "fall_time": fell,
        "steps": config.verify.steps,
        "sim_time": sim_time,
        "distance": float(np.linalg.norm(com[-1, :2] - com[0, :2])) if n else 0.0,
        "planned_distance": float(np.linalg.norm(plan.com[-1, :2] - plan.com[0, :2])),
        "pelvis_error_max": float(np.max(np.linalg.norm(pelvis - plan.pelvis[kp], axis=1))),
        "cop_vs_zmp_mean": float(np.mean(cop_err)) if cop_err else None,
        "cop_vs_zmp_max": float(np.max(cop_err)) if cop_err else None,
        "cop_vs_zmp_in_foot_mean": float(np.mean(foot_err)) if foot_err else None,
        "cop_vs_zmp_in_foot_max": float(np.max(foot_err)) if foot_err else None,
        "cop_vs_zmp_single_support_mean": float(np.mean(single)) if single else None,
        "cop_vs_zmp_single_support_max": float(np.max(single)) if single else None,
        "torque_rms_error": float(np.sqrt(np.mean((tq - tp) ** 2))),
        "torque_rms_plan": float(np.sqrt(np.mean(tp**2))),
        "work_per_step_at_control_rate": work / max(sim_time / config.gait.step_time, 1e-9),
        "planned_work_per_step": float(
            np.sum(np.abs(plan.tau * plan.qd))
            * dt
            / max(len(plan.t) * dt / config.gait.step_time, 1e-9)
        ),
        "joint_error_max": float(q_err.max()),
        "max_penetration": float(np.max(np.array(raw.pen))) if raw.pen else 0.0,
        "vertical_impulse_error": float(momentum_gap),
        "mean_normal_force_per_weight": float(np.mean(fz) / (m * g)) if n else 0.0,
    }


def _tree_kinematics(world: World, model: BipedModel, u: np.ndarray) -> dy.Kinematics:
    """The model's link frames at tree coordinates u (n, 20), vectorised over the rows."""
    return dy.forward_kinematics(
        sp.NP,
        model,
        (u[:, 0], u[:, 1], u[:, 2]),
        _rotation(u[:, 3], u[:, 4], u[:, 5]),
        [world.signs[j] * u[:, N_BASE + j] for j in range(N_JOINTS)],
    )


def _sphere_centres(world: World, model: BipedModel, u: np.ndarray) -> np.ndarray:
    """Centres (n, 8, 3) of the foot spheres at tree coordinates u (n, 20), left foot first:
    the model's forward kinematics, vectorised over the rows."""
    kin = _tree_kinematics(world, model, u)
    local = model.sole_corners() + np.array([0.0, 0.0, world.radius])
    out = []
    for link in FEET.values():
        p = np.stack([np.asarray(c, float) * np.ones(len(u)) for c in kin.p[link]], axis=-1)
        R = np.array(
            [
                [np.asarray(kin.R[link][r][c], float) * np.ones(len(u)) for c in range(3)]
                for r in range(3)
            ]
        )  # (3, 3, n)
        out.append(p[:, None, :] + np.einsum("rcn,sc->nsr", R, local))
    return np.concatenate(out, axis=1)


def _measured(
    world: World, model: BipedModel, config: BipedConfig, raw: _Raw, sim_time: float
) -> dict[str, Any]:
    """What the walk's every integration step says (`sim.kinds.biped.energy`): the work
    walked, chatter, the energy account and how far loaded feet creep."""
    v = config.verify
    if world.sensors is None or not raw.action:
        return {}
    trace = we.read_trace(world.mbs, world.sensors, lambda u: _sphere_centres(world, model, u))
    if len(trace.t) < 3:
        return {}
    _, qd, tau = we.joint_torques(
        trace, raw.action, world.signs, world.stiffness, world.damping, v.control_dt, N_BASE
    )
    per_joint = we.joint_work(trace, qd, tau)
    steps = max(sim_time / config.gait.step_time, 1e-9)
    shares = we.chatter(qd)
    worst = int(np.argmax(shares))
    forces = we.contact_forces(
        trace,
        world.ground,
        world.radius,
        world.k_eff,
        world.d_eff,
        config.terrain.mu,
        v.friction_zone,
    )
    kin = _tree_kinematics(world, model, trace.u[[0, -1]])
    z = np.asarray(dy.centre_of_mass(model, kin)[2], float)
    energy = we.energy_account(
        world.mbs,
        trace,
        qd,
        tau,
        forces,
        (float(z[0]), float(z[1])),
        model.mass,
        9.81,
        _push_work(config, trace),
    )
    parked = _parked_touching(world, trace, raw.parked, v.control_dt)
    return parked | {
        "work_per_step": float(per_joint.sum()) / steps,
        "work_per_step_by_joint": {
            name: float(w) / steps for name, w in zip(JOINTS, per_joint, strict=True)
        },
        "integration_steps": len(trace.t) - 1,
        "chatter_share": float(shares[worst]),
        "chatter_joint": JOINTS[worst],
        "energy": energy,
        "foot_slip_mean": we.foot_slip(trace, forces),
    }


def _parked_touching(
    world: World, trace: we.Trace, parked: list[list[bool]], dt: float
) -> dict[str, Any]:
    """How often a foot was parked (its contact off), and in how many control steps a parked
    foot could have touched the ground: a sphere's lowest point over the step below the
    highest ground under all the places it was in that step (`TerrainTop`). None, or the
    walk met less ground than it should have."""
    if not parked:
        return {}
    flags = np.array(parked, bool)  # (control steps, 2)
    k = np.clip(np.floor(trace.t / dt + 1e-9).astype(int), 0, len(flags) - 1)
    off = flags[k]  # (n, 2) in force at each stored step
    touching = 0
    steps, first = np.unique(k, return_index=True)  # the rows of each control step
    groups = flags[steps]
    if groups.any() and world.top is not None:
        p, r = trace.sphere_p, world.radius
        lo = np.minimum.reduceat(p[..., :2], first, axis=0) - r  # (groups, 8, 2)
        hi = np.maximum.reduceat(p[..., :2], first, axis=0) + r
        bottom = np.minimum.reduceat(p[..., 2], first, axis=0) - r  # (groups, 8)
        g, f = np.nonzero(groups)
        rows = (4 * f[:, None] + np.arange(4)).ravel()
        cols = np.repeat(g, 4)
        ground = world.top.highest(lo[cols, rows], hi[cols, rows])
        touching = int(np.sum((bottom[cols, rows] < ground).reshape(-1, 4).any(axis=1)))
    return {"parked_share": float(off.mean()), "parked_touching": touching}


def _push_work(config: BipedConfig, trace: we.Trace) -> float:
    """Work of `verify.push` on the pelvis (J): the force set at each control instant times
    the pelvis' velocity over the steps it is in force."""
    push, dt = config.verify.push, config.verify.control_dt
    if push is None:
        return 0.0
    t_set = np.floor(trace.t[:-1] / dt + 1e-9) * dt
    on = (push.at <= t_set) & (t_set < push.at + push.duration)
    yaw = trace.u[:-1, 3]
    power = push.force * (-np.sin(yaw) * trace.ud[:-1, 0] + np.cos(yaw) * trace.ud[:-1, 1])
    return float(np.sum(np.where(on, power, 0.0) * np.diff(trace.t)))


def _walked_steps(config: BipedConfig, summary: dict[str, Any]) -> dict[str, Any]:
    """Steps completed before a fall, and whether the robot survived `verify.push`."""
    v, T = config.verify, config.gait.step_time
    done = v.steps if not summary["fell"] else min(v.steps, int(summary["fall_time"] // T))
    out: dict[str, Any] = {"steps_walked": done}
    if v.push is not None:
        fall = summary["fall_time"]
        pushed = (summary["sim_time"] if fall is None else fall) > v.push.at
        out["push"] = v.push.model_dump() | {
            "applied": pushed,
            "survived": (fall is None) if pushed else None,
        }
    return out
