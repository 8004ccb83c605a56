"""Heightmaps every terrain kind shares: a heightmap file next to the scenario (`.npy` or a
greyscale `.png`), bilinear lookups of map stacks at many points at once (`GridSampler`),
and the surface as a triangle mesh (`Mesh`, `mesh`: the triangles Exudyn's wheels and feet
touch, and the mesh drawn in Foxglove and Rerun).

Grids: x = i * resolution, y = j * resolution, array index [j, i].
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from sim.core import foxglove as fg
from sim.core.config import FieldValueError
from sim.core.files import scenario_file

Strict = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
#: largest heightmap side, samples (a 4096 x 4096 float64 grid is 128 MB)
MAX_GRID = 4096


class HeightmapFile(BaseModel):
    """A heightmap next to the scenario: `.npy` (2D array, row index = y, metres times
    `height_scale`) or a greyscale `.png` (top row = largest y, white = `height_scale` m)."""

    model_config = Strict
    file: str = Field(min_length=1, max_length=255, description="path relative to the scenario")
    height_scale: float = Field(
        default=1.0, gt=0, le=1e4, description="m per unit (npy), m at white (png)"
    )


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


def read_heightmap(
    spec: HeightmapFile, folder: Path | None, field: str = "terrain.heightmap.file"
) -> np.ndarray:
    """The file's heights in metres (row index = y), or a FieldValueError on `field`."""
    path = scenario_file(spec.file, folder, field)
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            data = np.load(path, allow_pickle=False)
        elif suffix == ".png":
            data = _read_png(path, field)
        else:
            raise FieldValueError(field, f"unknown format {suffix!r}: use .npy or .png")
    except FieldValueError:
        raise
    except Exception as exc:  # numpy and Pillow raise many kinds on a damaged file
        raise FieldValueError(field, f"cannot read {spec.file}: {exc}") from None
    data = np.asarray(data)
    if data.ndim != 2 or not np.issubdtype(data.dtype, np.number):
        raise FieldValueError(
            field, f"needs a 2D numeric array, got shape {data.shape} {data.dtype}"
        )
    if min(data.shape) < 8 or max(data.shape) > MAX_GRID:
        raise FieldValueError(field, f"shape {data.shape}: each side must be 8..{MAX_GRID}")
    data = data.astype(float)
    if not np.all(np.isfinite(data)):
        raise FieldValueError(field, "contains NaN or infinite heights")
    return data * spec.height_scale


def _read_png(path: Path, field: str) -> np.ndarray:
    """Greyscale PNG as heights in [0, 1], flipped so that row 0 is y = 0."""
    from PIL import Image  # Pillow comes with matplotlib

    with Image.open(path) as img:
        if img.format != "PNG":
            raise FieldValueError(field, f"not a PNG file ({img.format})")
        if img.mode in ("I;16", "I;16B", "I;16L", "I"):
            arr = np.asarray(img, dtype=float) / 65535.0
        else:
            grey = img.convert("RGB")
            rgb = np.asarray(grey, dtype=float)
            if np.ptp(rgb, axis=2).max() > 1:
                raise FieldValueError(field, "PNG is not greyscale")
            arr = rgb[..., 0] / 255.0
    return arr[::-1].copy()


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


def mesh(terrain, spacing: float | None = None) -> Mesh:
    """The surface of a terrain (anything with `heights` and `resolution`) every `spacing` m
    (rounded to a multiple of the grid's; default the grid)."""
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


def height_colours(z: np.ndarray) -> list[dict[str, float]]:
    """Low ground blue-green, high ground sand to white."""
    s = (z - z.min()) / max(float(np.ptp(z)), 1e-9)
    stops = np.array([[0.15, 0.35, 0.3], [0.45, 0.55, 0.3], [0.75, 0.65, 0.45], [0.95, 0.93, 0.9]])
    pos = s * (len(stops) - 1)
    i = np.minimum(pos.astype(int), len(stops) - 2)
    f = (pos - i)[:, None]
    rgb = stops[i] * (1 - f) + stops[i + 1] * f
    return [fg.color(*c) for c in rgb]
