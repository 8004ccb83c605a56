"""The terrain, built once per scenario and shared by the planner, the objectives, the CasADi
refinement, the Exudyn mesh and the pictures.

Heights live on a regular grid, x = i * resolution, y = j * resolution, array index [j, i].
Derived maps, all on the same grid:

- `grad`: the surface's gradient (dz/dx, dz/dy), central differences;
- `grad_fp`: the gradient of the surface smoothed over the rover's footprint, the slope the
  chassis feels (roll and pitch); `slope` = atan |grad_fp|;
- `roughness`: rms of the surface about its footprint-smoothed self, m;
- `clearance`: distance to the nearest rock's edge (exact for the circles), m, and its gradient
  `clearance_grad` (a unit vector away from the nearest rock).

`GridSampler` samples any stack of these maps at many points at once (bilinear), the one
lookup the vectorised planner and quasi-static model make.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from sim.kinds.rover.config import RoverConfig, grid_shape

#: rocks keep this far (m) beyond the rover's reach from the start and the goal
ROCK_KEEP_OUT = 0.5


@dataclass(frozen=True)
class Terrain:
    resolution: float
    heights: np.ndarray  # (ny, nx) m, rocks included
    rocks: np.ndarray  # (R, 3): x, y, radius (m)
    rock_height: np.ndarray  # (R,) m, cap heights
    footprint: float  # m, smoothing length of the chassis maps
    grad: np.ndarray = field(repr=False)  # (ny, nx, 2)
    grad_fp: np.ndarray = field(repr=False)  # (ny, nx, 2)
    slope: np.ndarray = field(repr=False)  # (ny, nx) rad
    roughness: np.ndarray = field(repr=False)  # (ny, nx) m
    clearance: np.ndarray = field(repr=False)  # (ny, nx) m
    clearance_grad: np.ndarray = field(repr=False)  # (ny, nx, 2)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float]:
        ny, nx = self.shape
        return ((nx - 1) * self.resolution, (ny - 1) * self.resolution)

    @property
    def xs(self) -> np.ndarray:
        return np.arange(self.shape[1]) * self.resolution

    @property
    def ys(self) -> np.ndarray:
        return np.arange(self.shape[0]) * self.resolution

    def inside(self, xy: np.ndarray, pad: float = 0.0) -> np.ndarray:
        """Whether points (..., 2) lie on the terrain with `pad` to spare."""
        sx, sy = self.extent
        x, y = xy[..., 0], xy[..., 1]
        return (x >= pad) & (x <= sx - pad) & (y >= pad) & (y <= sy - pad)

    def rock_clearance(self, xy: np.ndarray) -> np.ndarray:
        """Exact distance (m) from points (..., 2) to the nearest rock's edge (inf if none)."""
        if not len(self.rocks):
            return np.full(xy.shape[:-1], np.inf)
        d = np.linalg.norm(xy[..., None, :] - self.rocks[:, :2], axis=-1) - self.rocks[:, 2]
        return d.min(axis=-1)

    def sampler(self, *names: str) -> GridSampler:
        """A sampler over the named maps (2-vector maps count as two channels)."""
        chans = []
        for n in names:
            a = getattr(self, n)
            chans.append(a[..., None] if a.ndim == 2 else a)
        return GridSampler(np.concatenate(chans, axis=-1), self.resolution)


class GridSampler:
    """Bilinear lookups of a (ny, nx, C) stack of maps at many points at once; points are
    clamped to the grid (the callers test `Terrain.inside` themselves)."""

    def __init__(self, stack: np.ndarray, resolution: float):
        self.stack = np.ascontiguousarray(stack, dtype=float)
        self.ny, self.nx, self.c = self.stack.shape
        self.inv = 1.0 / resolution
        self.flat = self.stack.reshape(-1, self.c)

    def __call__(self, xy: np.ndarray) -> np.ndarray:
        """Values (..., C) at points (..., 2)."""
        u = xy[..., 0] * self.inv
        v = xy[..., 1] * self.inv
        np.maximum(u, 0.0, out=u)
        np.minimum(u, self.nx - 1.000001, out=u)
        np.maximum(v, 0.0, out=v)
        np.minimum(v, self.ny - 1.000001, out=v)
        i = u.astype(np.intp)
        j = v.astype(np.intp)
        fu = (u - i)[..., None]
        fv = (v - j)[..., None]
        k = j * self.nx + i
        f = self.flat
        a = f[k]
        b = f[k + 1]
        c = f[k + self.nx]
        d = f[k + self.nx + 1]
        a += (b - a) * fu
        c += (d - c) * fu
        a += (c - a) * fv
        return a


# -- building -------------------------------------------------------------------------------
def build_terrain(config: RoverConfig) -> Terrain:
    """The scenario's terrain; every random draw from one Generator seeded by the scenario."""
    rng = np.random.default_rng(config.seed)
    t = config.terrain
    res = t.resolution
    ny, nx = grid_shape(config)
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    sx, sy = config.extent
    if config.heightmap is not None:
        z = np.array(config.heightmap, dtype=float)
    else:
        z = np.zeros((ny, nx))
    features = [(f.type, f.center, f.radius, f.size, f.rim) for f in t.features]
    for kind, spec in (("hill", t.hills), ("crater", t.craters)):
        for _ in range(spec.count):
            c = (float(rng.uniform(0, sx)), float(rng.uniform(0, sy)))
            features.append(
                (kind, c, float(rng.uniform(*spec.radius)), float(rng.uniform(*spec.size)), 0.25)
            )
    for kind, c, radius, size, rim in features:
        s = np.hypot(X - c[0], Y - c[1]) / radius
        if kind == "hill":
            z += size * np.exp(-(s**2))
        else:
            bowl = np.where(s < 1.0, (1.0 - s**2) ** 2, 0.0)
            z += size * (rim * np.exp(-(((s - 1.0) / 0.3) ** 2)) - bowl)
    for ramp in t.ramps:
        a = np.asarray(ramp.start)
        e = np.asarray(ramp.end) - a
        length = float(np.linalg.norm(e))
        u = e / length
        along = ((X - a[0]) * u[0] + (Y - a[1]) * u[1]) / length
        across = np.abs(-(X - a[0]) * u[1] + (Y - a[1]) * u[0])
        edge = min(1.0, 0.25 * ramp.width)
        side = _smoothstep((0.5 * ramp.width - across) / edge + 0.5)
        z += ramp.height * _smoothstep(along) * side * (along >= 0)
    if t.roughness.amplitude > 0:
        noise = ndimage.gaussian_filter(
            rng.standard_normal((ny, nx)), sigma=max(0.5, t.roughness.wavelength / (2 * res))
        )
        z += t.roughness.amplitude * noise / max(float(noise.std()), 1e-12)

    rocks = _rocks(config, rng)
    cap = config.rocks.height_ratio * rocks[:, 2]
    for (cx, cy, r), h in zip(rocks, cap, strict=True):
        q = 1.0 - ((X - cx) ** 2 + (Y - cy) ** 2) / r**2
        z += h * np.sqrt(np.maximum(q, 0.0))
    footprint = t.footprint or config.rover.wheelbase + 2 * config.rover.wheel_radius
    return derive(z, res, rocks, cap, footprint)


def derive(
    z: np.ndarray, res: float, rocks: np.ndarray, cap: np.ndarray, footprint: float
) -> Terrain:
    """The derived maps of a height grid (see the module docstring)."""
    gy, gx = np.gradient(z, res)
    sigma = max(0.5, 0.5 * footprint / res)
    smooth = ndimage.gaussian_filter(z, sigma=sigma, mode="nearest")
    sgy, sgx = np.gradient(smooth, res)
    grad_fp = np.stack([sgx, sgy], axis=-1)
    rough = np.sqrt(ndimage.gaussian_filter((z - smooth) ** 2, sigma=sigma, mode="nearest"))
    ny, nx = z.shape
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    pts = np.stack([X, Y], axis=-1)
    if len(rocks):
        clear = np.full((ny, nx), np.inf)
        away = np.zeros((ny, nx, 2))
        for cx, cy, r in rocks:  # one pass per rock keeps memory at one grid
            d = pts - (cx, cy)
            n = np.hypot(d[..., 0], d[..., 1])
            dist = n - r
            closer = dist < clear
            clear = np.where(closer, dist, clear)
            unit = d / np.maximum(n, 1e-9)[..., None]
            away = np.where(closer[..., None], unit, away)
        big = 10.0 * math.hypot(nx * res, ny * res)
        clear = np.minimum(clear, big)
    else:
        clear = np.full((ny, nx), 10.0 * math.hypot(nx * res, ny * res))
        away = np.zeros((ny, nx, 2))
    return Terrain(
        resolution=res,
        heights=z,
        rocks=rocks,
        rock_height=np.asarray(cap, float),
        footprint=footprint,
        grad=np.stack([gx, gy], axis=-1),
        grad_fp=grad_fp,
        slope=np.arctan(np.hypot(sgx, sgy)),
        roughness=rough,
        clearance=clear,
        clearance_grad=away,
    )


def _smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def _rocks(config: RoverConfig, rng: np.random.Generator) -> np.ndarray:
    """Fixed rocks, then `random.count` drawn uniformly, kept clear of start and goal."""
    out = [(r.center[0], r.center[1], r.radius) for r in config.rocks.fixed]
    spec = config.rocks.random
    sx, sy = config.extent
    keep = config.rover.footprint_radius + config.rover.clearance + ROCK_KEEP_OUT
    ends = np.array([config.start, config.goal], float)
    placed = 0
    for _ in range(100 * spec.count):
        if placed == spec.count:
            break
        r = float(rng.uniform(*spec.radius))
        c = np.array([rng.uniform(r, sx - r), rng.uniform(r, sy - r)])
        if np.min(np.linalg.norm(ends - c, axis=1)) - r < keep:
            continue
        out.append((float(c[0]), float(c[1]), r))
        placed += 1
    return np.array(out, float).reshape(-1, 3)


# -- meshes ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Mesh:
    """The surface as triangles (the one Exudyn's wheels touch): vertices (rows * cols, 3) on a
    grid, counter-clockwise triangles (normals up) split along each cell's a-c diagonal."""

    points: np.ndarray
    triangles: np.ndarray
    xs: np.ndarray
    ys: np.ndarray

    def height(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Height (k,) and upward unit normal (k, 3) of the piecewise-linear surface at (k, 2)."""
        xs, ys = self.xs, self.ys
        n, m = len(xs), len(ys)
        i = np.clip(np.searchsorted(xs, xy[:, 0], side="right") - 1, 0, n - 2)
        j = np.clip(np.searchsorted(ys, xy[:, 1], side="right") - 1, 0, m - 2)
        dx = xs[i + 1] - xs[i]
        dy = ys[j + 1] - ys[j]
        u = (xy[:, 0] - xs[i]) / dx
        v = (xy[:, 1] - ys[j]) / dy
        z = self.points[:, 2].reshape(m, n)
        za, zb = z[j, i], z[j, i + 1]
        zc, zd = z[j + 1, i + 1], z[j + 1, i]
        lower = u >= v  # triangle (a, b, c) below the diagonal a-c, else (a, c, d)
        h = np.where(lower, za + u * (zb - za) + v * (zc - zb), za + u * (zc - zd) + v * (zd - za))
        gx = np.where(lower, (zb - za) / dx, (zc - zd) / dx)
        gy = np.where(lower, (zc - zb) / dy, (zd - za) / dy)
        nrm = np.column_stack([-gx, -gy, np.ones_like(gx)])
        return h, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def mesh(terrain: Terrain, spacing: float | None = None) -> Mesh:
    """The surface every `spacing` m (rounded to a multiple of the grid's; default the grid)."""
    stride = 1 if spacing is None else max(1, round(spacing / terrain.resolution))
    z = terrain.heights
    ny, nx = z.shape
    jj = _strided(ny, stride)
    ii = _strided(nx, stride)
    zz = z[np.ix_(jj, ii)]
    xs, ys = ii * terrain.resolution, jj * terrain.resolution
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X.ravel(), Y.ravel(), zz.ravel()])
    m, n = zz.shape
    idx = np.arange(m * n).reshape(m, n)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tris = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return Mesh(points=pts, triangles=tris, xs=xs.astype(float), ys=ys.astype(float))


def _strided(n: int, stride: int) -> np.ndarray:
    idx = np.arange(0, n, stride)
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)
