"""The walk's terrain and its geometric features (numpy and scipy only: built at validation).

Heights on a grid, x = i * resolution, y = j * resolution, index [j, i] (as
`sim.core.heightmap`). Features, on the same grid (Garrido et al. 2013, lecture 20):

- `gradient`: |grad h|, central differences;
- `variance`: the spherical variance of the unit surface normals over a window,
  sv = 1 - |mean of the normals| (0 on a plane, growing with roughness);
- the height relative to the ground's median level (`h_start`, the reference).

Obstacles are where the ground is steeper than `speed.max_slope` or deeper than
`speed.max_depth` below the ground's median level, less those narrower than `speed.step_over` (a
morphological opening: a crack the robot steps over is not an obstacle, its cells are just
slow); the free space's connected parts decide whether the goal can be reached at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage

from sim.core.heightmap import GridSampler


@dataclass(frozen=True)
class WalkGround:
    resolution: float
    heights: np.ndarray  # (ny, nx) m
    h_start: float
    gradient: np.ndarray = field(repr=False)
    grad: np.ndarray = field(repr=False)  # (ny, nx, 2)
    variance: np.ndarray = field(repr=False)
    obstacle: np.ndarray = field(repr=False)  # bool
    too_steep: np.ndarray = field(repr=False)
    too_deep: np.ndarray = field(repr=False)
    labels: np.ndarray = field(repr=False)  # free space components (0 on obstacles)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float]:
        ny, nx = self.shape
        return ((nx - 1) * self.resolution, (ny - 1) * self.resolution)

    def cell(self, xy) -> tuple[int, int]:
        """(j, i) of the sample nearest to a point."""
        ny, nx = self.shape
        i = min(max(round(xy[0] / self.resolution), 0), nx - 1)
        j = min(max(round(xy[1] / self.resolution), 0), ny - 1)
        return j, i

    def cells(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (j, i) of the samples nearest to points (n, 2), as `cell`
        gives them one at a time (halves round to even in both)."""
        ny, nx = self.shape
        i = np.clip(np.rint(pts[:, 0] / self.resolution), 0, nx - 1).astype(int)
        j = np.clip(np.rint(pts[:, 1] / self.resolution), 0, ny - 1).astype(int)
        return j, i

    def blocked(self, xy) -> str:
        """Why the point is on an obstacle ('' if it is not)."""
        j, i = self.cell(xy)
        if not self.obstacle[j, i]:
            return ""
        h = self.heights[j, i] - self.h_start
        if self.too_deep[j, i]:
            return f"ground {-h:.3f} m below its usual level"
        deg = math.degrees(math.atan(self.gradient[j, i]))
        return f"ground sloping {deg:.0f} deg"

    def connected(self, a, b) -> bool:
        la, lb = self.labels[self.cell(a)], self.labels[self.cell(b)]
        return bool(la and la == lb)

    def sampler(self, *names: str) -> GridSampler:
        chans = []
        for n in names:
            v = getattr(self, n)
            chans.append(v[..., None] if v.ndim == 2 else v)
        return GridSampler(np.concatenate(chans, axis=-1), self.resolution)

    @cached_property
    def _heights(self) -> GridSampler:
        return self.sampler("heights")

    def height(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear heights at points (..., 2)."""
        return self._heights(np.asarray(xy, float))[..., 0]


def heights(config) -> np.ndarray:
    """The height grid of a walk config: a file, or flat ground with ditches, bumps and
    seeded roughness (every draw from the scenario seed)."""
    t = config.terrain
    ny, nx = config.grid_shape
    res = t.resolution
    z = np.array(config.heightmap, float) if config.heightmap is not None else np.zeros((ny, nx))
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    pts = np.stack([X, Y], axis=-1)
    for b in t.bumps:
        r2 = ((X - b.center[0]) ** 2 + (Y - b.center[1]) ** 2) / b.radius**2
        z += b.height * np.exp(-r2)
    for d in t.ditches:
        z -= _ditch(pts, d)
    if t.roughness.amplitude > 0:
        rng = np.random.default_rng(config.seed)
        noise = ndimage.gaussian_filter(
            rng.standard_normal((ny, nx)), sigma=max(0.5, t.roughness.wavelength / (2 * res))
        )
        z += t.roughness.amplitude * noise / max(float(noise.std()), 1e-12)
    return z


def _ditch(pts: np.ndarray, d) -> np.ndarray:
    """Depth (>= 0) of one ditch at grid points (ny, nx, 2): the nearest point of its
    centreline gives the local width and depth; the side falls smoothly over `wall`."""
    P = np.asarray(d.points, float)
    W = np.asarray(d.width, float)
    D = np.asarray(d.depth, float)
    A = np.asarray(d.wall if isinstance(d.wall, list) else [d.wall] * len(P), float)
    wall = np.zeros(pts.shape[:2])
    best = np.full(pts.shape[:2], np.inf)
    width = np.zeros(pts.shape[:2])
    depth = np.zeros(pts.shape[:2])
    for k in range(len(P) - 1):
        a, b = P[k], P[k + 1]
        ab = b - a
        u = np.clip(((pts - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        dist = np.linalg.norm(pts - (a + u[..., None] * ab), axis=-1)
        closer = dist < best
        best = np.where(closer, dist, best)
        width = np.where(closer, W[k] + u * (W[k + 1] - W[k]), width)
        depth = np.where(closer, D[k] + u * (D[k + 1] - D[k]), depth)
        wall = np.where(closer, A[k] + u * (A[k + 1] - A[k]), wall)
    # 1 inside half the width, falling to 0 over the wall beyond it (smoothstep)
    s = np.clip((0.5 * width + wall - best) / wall, 0.0, 1.0)
    return depth * s * s * (3 - 2 * s)


def build(config) -> WalkGround:
    """Heights and features of a walk config."""
    z = heights(config)
    res = config.terrain.resolution
    sp = config.speed
    gy, gx = np.gradient(z, res)
    grad = np.hypot(gx, gy)
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1) / np.sqrt(1 + grad**2)[..., None]
    size = max(1, round(sp.window / res))
    mean = np.stack([ndimage.uniform_filter(n[..., k], size, mode="nearest") for k in range(3)], -1)
    variance = np.clip(1.0 - np.linalg.norm(mean, axis=-1), 0.0, 1.0)
    h0 = float(np.median(z))  # the ground's usual level (the start may be off it)
    steep = grad > math.tan(sp.max_slope)
    deep = (h0 - z) > sp.max_depth
    raw = steep | deep
    k = round(sp.step_over / res)
    if k >= 1:  # obstacles narrower than step_over vanish: they are stepped over
        structure = np.ones((k + 1, k + 1), bool)
        obstacle = ndimage.binary_opening(raw, structure=structure)
    else:
        obstacle = raw
    labels, _ = ndimage.label(~obstacle)
    return WalkGround(
        resolution=res,
        heights=z,
        h_start=h0,
        gradient=grad,
        grad=np.stack([gx, gy], axis=-1),
        variance=variance,
        obstacle=obstacle,
        too_steep=steep,
        too_deep=deep,
        labels=labels,
    )
