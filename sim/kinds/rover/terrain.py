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

from sim.core.heightmap import GridSampler, Mesh, mesh
from sim.kinds.rover.config import RoverConfig, grid_shape

__all__ = ["GridSampler", "Mesh", "Terrain", "build_terrain", "derive", "mesh"]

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
