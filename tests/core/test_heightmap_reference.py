"""sim.core.heightmap against independent references: scipy's bilinear interpolator for
`GridSampler`, planes through each triangle's three vertices (numpy.linalg.solve) for `Mesh`,
hand-worked colours, and heightmap files written here and read back."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.interpolate import RegularGridInterpolator

from sim.core.config import FieldValueError
from sim.core.heightmap import (
    MAX_GRID,
    GridSampler,
    HeightmapFile,
    height_colours,
    mesh,
    read_heightmap,
)

# a non-square grid with a non-unit cell: x spans 13 * 0.4 = 5.2 m, y spans 8 * 0.4 = 3.2 m
NY, NX, RES = 9, 14, 0.4


def _random_terrain(seed: int = 0, ny: int = NY, nx: int = NX, res: float = RES):
    z = np.random.default_rng(seed).normal(0.0, 0.5, (ny, nx))
    return SimpleNamespace(heights=z, resolution=res)


def _plane_through(tri: np.ndarray) -> np.ndarray:
    """(a, b, c) of z = a x + b y + c through three 3D points, solved by hand."""
    A = np.column_stack([tri[:, 0], tri[:, 1], np.ones(3)])
    return np.linalg.solve(A, tri[:, 2])


def _containing_triangle(m, p: np.ndarray) -> np.ndarray:
    """The three vertices (3, 3) of the mesh triangle holding p (barycentric test)."""
    tri = m.points[m.triangles]
    a = tri[:, 0, :2]
    edges = np.stack([tri[:, 1, :2] - a, tri[:, 2, :2] - a], axis=-1)  # (T, 2, 2)
    lam = np.linalg.solve(edges, (p - a)[..., None])[..., 0]
    holds = (lam.min(axis=1) >= -1e-12) & (lam.sum(axis=1) <= 1 + 1e-12)
    assert holds.any(), f"no triangle holds {p}"
    return tri[np.argmax(holds)]


# -- GridSampler ---------------------------------------------------------------------------
def test_sampler_is_bilinear_on_random_maps_of_a_non_square_grid() -> None:
    """Three random channels on a 9 x 14 grid of 0.4 m: scipy's linear interpolator agrees."""
    rng = np.random.default_rng(1)
    stack = rng.normal(size=(NY, NX, 3))
    xs, ys = np.arange(NX) * RES, np.arange(NY) * RES
    ref = RegularGridInterpolator((ys, xs), stack, method="linear")
    pts = np.column_stack([rng.uniform(0, xs[-1], 200), rng.uniform(0, ys[-1], 200)])
    got = GridSampler(stack, RES)(pts)
    assert got.shape == (200, 3)
    assert got == pytest.approx(ref(pts[:, ::-1]), abs=1e-12)


def test_sampler_reproduces_nodes_and_clamps_outside_points() -> None:
    """Every node's value comes back; points off the grid take the nearest edge's value."""
    rng = np.random.default_rng(2)
    stack = rng.normal(size=(NY, NX, 2))
    s = GridSampler(stack, RES)
    X, Y = np.meshgrid(np.arange(NX) * RES, np.arange(NY) * RES)
    nodes = np.stack([X, Y], axis=-1)  # (NY, NX, 2): any leading shape works
    assert s(nodes) == pytest.approx(stack, abs=1e-5)
    sx, sy = (NX - 1) * RES, (NY - 1) * RES
    y = 1.3 * RES
    fy = 0.3  # bilinear along y between rows 1 and 2
    west = stack[1, 0] * (1 - fy) + stack[2, 0] * fy
    east = stack[1, -1] * (1 - fy) + stack[2, -1] * fy
    out = s(np.array([[-3.0, y], [sx + 5.0, y], [2 * RES, -1.0], [2 * RES, sy + 4.0]]))
    assert out[0] == pytest.approx(west, abs=1e-5)
    assert out[1] == pytest.approx(east, abs=1e-5)
    assert out[2] == pytest.approx(stack[0, 2], abs=1e-5)
    assert out[3] == pytest.approx(stack[-1, 2], abs=1e-5)
    corners = s(np.array([[sx, sy], [0.0, 0.0], [sx, 0.0], [0.0, sy]]))
    expect = [stack[-1, -1], stack[0, 0], stack[0, -1], stack[-1, 0]]
    assert corners == pytest.approx(np.array(expect), abs=1e-5)


def test_sampler_of_integer_maps_interpolates_in_floats() -> None:
    """An integer stack is looked up as floats: halfway between 0 and 1 is 0.5."""
    stack = np.zeros((NY, NX, 1), np.int64)
    stack[:, 1] = 1
    assert GridSampler(stack, RES)(np.array([[0.5 * RES, RES]]))[0, 0] == pytest.approx(0.5)


def test_sampler_leaves_its_input_points_alone() -> None:
    """The lookup clamps copies: the caller's points (outside ones too) are unchanged."""
    pts = np.array([[-1.0, 0.5], [99.0, 99.0], [1.0, 1.0]])
    before = pts.copy()
    GridSampler(np.zeros((NY, NX, 1)), RES)(pts)
    assert np.array_equal(pts, before)


# -- Mesh ----------------------------------------------------------------------------------
def test_mesh_vertices_are_the_grid_with_ccw_triangles_on_every_cell() -> None:
    """Vertices at (i res, j res, z[j, i]); 2 triangles a cell, normals up, covering the map."""
    t = _random_terrain(3)
    m = mesh(t)
    X, Y = np.meshgrid(np.arange(NX) * RES, np.arange(NY) * RES)
    assert m.points == pytest.approx(np.column_stack([X.ravel(), Y.ravel(), t.heights.ravel()]))
    assert m.xs == pytest.approx(np.arange(NX) * RES) and m.ys == pytest.approx(np.arange(NY) * RES)
    assert m.triangles.shape == (2 * (NX - 1) * (NY - 1), 3)
    p = m.points[m.triangles][..., :2]
    u, v = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    assert np.all(cross > 0)  # counter-clockwise seen from above: normals up
    assert cross.sum() / 2 == pytest.approx((NX - 1) * (NY - 1) * RES**2)  # the map's area
    assert len({tuple(sorted(tr)) for tr in m.triangles.tolist()}) == len(m.triangles)


def test_mesh_height_reproduces_random_vertices_exactly() -> None:
    """At every vertex (last row and column included) the height is the vertex's."""
    t = _random_terrain(4)
    m = mesh(t)
    h, n = m.height(m.points[:, :2])
    assert h == pytest.approx(m.points[:, 2], abs=1e-12)
    assert np.linalg.norm(n, axis=1) == pytest.approx(1.0) and np.all(n[:, 2] > 0)


def test_mesh_height_is_the_plane_of_the_triangle_holding_the_point() -> None:
    """Random heights: height and normal are the plane through the holding triangle's vertices."""
    # Random points on random heights: height and normal of the plane through the three
    # vertices of the triangle they lie in (found by barycentric coordinates, solved by hand).
    t = _random_terrain(5)
    m = mesh(t)
    rng = np.random.default_rng(6)
    pts = np.column_stack([rng.uniform(0, m.xs[-1], 120), rng.uniform(0, m.ys[-1], 120)])
    h, n = m.height(pts)
    for k, p in enumerate(pts):
        a, b, c = _plane_through(_containing_triangle(m, p))
        assert h[k] == pytest.approx(a * p[0] + b * p[1] + c, abs=1e-10)
        up = np.array([-a, -b, 1.0]) / np.sqrt(a * a + b * b + 1)
        assert n[k] == pytest.approx(up, abs=1e-10)


def test_mesh_height_just_off_the_grid_extends_the_edge_triangles() -> None:
    """Points 5 cm off each edge follow the next edge triangle's plane (no wrap-around)."""
    # Random heights, points 5 cm beyond each edge: the plane of the edge triangle next to
    # them, extended (no wrap-around to the far side of the grid).
    t = _random_terrain(15)
    m = mesh(t)
    rng = np.random.default_rng(16)
    ex, ey = m.xs[-1], m.ys[-1]
    y = rng.uniform(0.1, ey - 0.1, 10)
    x = rng.uniform(0.1, ex - 0.1, 10)
    off = [(-0.05, yy, 1e-9, yy) for yy in y] + [(xx, -0.05, xx, 1e-9) for xx in x]
    off += [(ex + 0.05, yy, ex - 1e-9, yy) for yy in y] + [
        (xx, ey + 0.05, xx, ey - 1e-9) for xx in x
    ]
    for px, py, qx, qy in off:
        a, b, c = _plane_through(_containing_triangle(m, np.array([qx, qy])))
        h, _ = m.height(np.array([[px, py]]))
        assert h[0] == pytest.approx(a * px + b * py + c, abs=1e-9), (px, py)


def test_mesh_height_is_continuous_across_each_cells_diagonal() -> None:
    """Both sides of every cell's a-c diagonal meet on it; each side follows its own triangle."""
    t = _random_terrain(7)
    m = mesh(t)
    eps = 1e-7
    for j in range(NY - 1):
        for i in range(NX - 1):
            x0, y0 = m.xs[i], m.ys[j]
            s = 0.37 * RES  # a point on the diagonal, then just below and above it
            on = np.array([[x0 + s, y0 + s]])
            below = on + np.array([[eps, -eps]])
            above = on + np.array([[-eps, eps]])
            h_on, _ = m.height(on)
            h_b, n_b = m.height(below)
            h_a, n_a = m.height(above)
            assert h_b[0] == pytest.approx(h_on[0], abs=1e-6)
            assert h_a[0] == pytest.approx(h_on[0], abs=1e-6)
            z = t.heights
            va = (x0, y0, z[j, i])
            vb = (x0 + RES, y0, z[j, i + 1])
            vc = (x0 + RES, y0 + RES, z[j + 1, i + 1])
            vd = (x0, y0 + RES, z[j + 1, i])
            for tri, hh, nn, p in (
                (np.array([va, vb, vc]), h_b, n_b, below[0]),
                (np.array([va, vc, vd]), h_a, n_a, above[0]),
            ):
                pa, pb, pc = _plane_through(tri)
                assert hh[0] == pytest.approx(pa * p[0] + pb * p[1] + pc, abs=1e-10)
                assert nn[0] == pytest.approx(
                    np.array([-pa, -pb, 1.0]) / np.sqrt(pa * pa + pb * pb + 1), abs=1e-9
                )


def test_mesh_of_a_tilted_plane_is_exact_with_a_stride() -> None:
    """A tilted plane meshed every 3rd node (last cell narrower) is exact everywhere."""
    # z = a x + b y + c, sampled every 3rd node (the last cell narrower): exact height and
    # normal everywhere, and the vertices are every 3rd node plus the last.
    ny, nx, res = 11, 17, 0.3
    a, b, c = 0.7, -0.25, 2.0
    X, Y = np.meshgrid(np.arange(nx) * res, np.arange(ny) * res)
    m = mesh(SimpleNamespace(heights=a * X + b * Y + c, resolution=res), spacing=0.9)
    assert m.xs == pytest.approx(np.array([0, 3, 6, 9, 12, 15, 16]) * res)
    assert m.ys == pytest.approx(np.array([0, 3, 6, 9, 10]) * res)
    assert len(m.points) == 7 * 5 and len(m.triangles) == 2 * 6 * 4
    rng = np.random.default_rng(8)
    pts = np.column_stack([rng.uniform(0, 16 * res, 100), rng.uniform(0, 10 * res, 100)])
    h, n = m.height(pts)
    assert h == pytest.approx(a * pts[:, 0] + b * pts[:, 1] + c, abs=1e-12)
    assert n == pytest.approx(
        np.tile(np.array([-a, -b, 1.0]) / np.sqrt(a * a + b * b + 1), (100, 1))
    )


@pytest.mark.parametrize(("spacing", "stride"), [(None, 1), (0.1, 1), (0.3, 1), (0.5, 2), (1.0, 4)])
def test_mesh_spacing_rounds_to_a_multiple_of_the_grid(spacing, stride) -> None:
    """spacing / resolution rounded, at least 1, the last row and column always kept."""
    t = _random_terrain(9, ny=10, nx=13, res=0.25)
    m = mesh(t, spacing)
    expect = np.unique(np.append(np.arange(0, 13, stride), 12)) * 0.25
    assert m.xs == pytest.approx(expect)
    assert m.ys == pytest.approx(np.unique(np.append(np.arange(0, 10, stride), 9)) * 0.25)
    assert m.xs.dtype == float and m.ys.dtype == float
    assert m.height(m.points[:, :2])[0] == pytest.approx(m.points[:, 2], abs=1e-12)


def test_mesh_height_of_random_heights_with_a_stride_uses_the_kept_vertices() -> None:
    """With a stride the narrower last cell still interpolates its own corner vertices."""
    t = _random_terrain(10, ny=10, nx=13, res=0.25)
    m = mesh(t, 0.75)  # stride 3: xs 0,3,6,9,12 ; ys 0,3,6,9
    rng = np.random.default_rng(11)
    pts = np.column_stack([rng.uniform(0, 3.0, 60), rng.uniform(0, 2.25, 60)])
    h, _ = m.height(pts)
    for k, p in enumerate(pts):
        pa, pb, pc = _plane_through(_containing_triangle(m, p))
        assert h[k] == pytest.approx(pa * p[0] + pb * p[1] + pc, abs=1e-10)


# -- colours -------------------------------------------------------------------------------
STOPS = [(0.15, 0.35, 0.3), (0.45, 0.55, 0.3), (0.75, 0.65, 0.45), (0.95, 0.93, 0.9)]


def test_height_colours_run_through_the_stops_linearly() -> None:
    """Lowest = first stop, highest = last, thirds hit the stops, halfway between is the mean."""
    z = np.array([2.0, 3.0, 4.0, 5.0, 2.5, 4.5, 3.25])  # span 3: stops at 2, 3, 4, 5
    cols = height_colours(z)
    rgb = np.array([[c["r"], c["g"], c["b"]] for c in cols])
    assert all(c["a"] == 1.0 for c in cols)
    s = np.array(STOPS)
    expect = [
        s[0],
        s[1],
        s[2],
        s[3],
        (s[0] + s[1]) / 2,
        (s[2] + s[3]) / 2,
        0.75 * s[1] + 0.25 * s[2],
    ]
    assert rgb == pytest.approx(np.array(expect), abs=1e-12)


def test_height_colours_spread_a_small_span_over_all_stops() -> None:
    """A 3 mm span still runs from the first stop to the last."""
    cols = height_colours(np.array([1.0, 1.0015, 1.003]))
    rgb = np.array([[c["r"], c["g"], c["b"]] for c in cols])
    s = np.array(STOPS)
    assert rgb == pytest.approx(np.array([s[0], (s[1] + s[2]) / 2, s[3]]), abs=1e-9)


def test_height_colours_of_flat_ground_are_the_lowest_stop() -> None:
    """A flat map (no spread) is all the first stop, no division by zero."""
    rgb = np.array([(c["r"], c["g"], c["b"]) for c in height_colours(np.full(5, 3.0))])
    assert rgb == pytest.approx(np.tile(STOPS[0], (5, 1)))


# -- files ---------------------------------------------------------------------------------
def _read(folder: Path, name: str, scale: float = 1.0, field: str = "terrain.heightmap.file"):
    return read_heightmap(HeightmapFile(file=name, height_scale=scale), folder, field)


def _message(info) -> tuple[str, str]:
    _, field, msg = str(info.value).split("\x1f")
    return field, msg


def test_npy_heights_come_back_scaled_and_as_float(tmp_path: Path) -> None:
    """Integer .npy (upper-case suffix too) read as float metres times height_scale."""
    z = np.arange(8 * 9, dtype=np.int32).reshape(8, 9)
    with (tmp_path / "h.NPY").open("wb") as out:
        np.save(out, z)
    got = _read(tmp_path, "h.NPY", 2.5)
    assert got.dtype == float and got == pytest.approx(2.5 * z)
    assert HeightmapFile(file="h.npy").height_scale == 1.0


def test_png_8_and_16_bit_are_flipped_so_row_0_is_south(tmp_path: Path) -> None:
    """8-bit grey: 255 = height_scale; 16-bit: 65535 = height_scale; top row = largest y."""
    from PIL import Image

    rng = np.random.default_rng(12)
    g8 = rng.integers(0, 256, (8, 10)).astype(np.uint8)
    Image.fromarray(g8, mode="L").save(tmp_path / "a.png")
    assert _read(tmp_path, "a.png", 3.0) == pytest.approx(3.0 * g8[::-1] / 255.0)
    g16 = rng.integers(0, 65536, (9, 8)).astype(np.uint16)
    Image.fromarray(g16).save(tmp_path / "b.png")
    assert _read(tmp_path, "b.png", 2.0) == pytest.approx(2.0 * g16[::-1] / 65535.0)
    rgb = np.repeat(g8[..., None], 3, axis=2)
    rgb[0, 0, 1] += 1 if rgb[0, 0, 1] < 255 else -1  # off-grey by one level: still grey
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.png")
    assert _read(tmp_path, "c.png") == pytest.approx(g8[::-1] / 255.0)


def test_coloured_and_mislabelled_pictures_are_refused(tmp_path: Path) -> None:
    """A colour PNG, a JPEG named .png and an unknown suffix, each a FieldValueError."""
    from PIL import Image

    rgb = np.zeros((8, 8, 3), np.uint8)
    rgb[2, 3] = (10, 12, 10)  # two levels off grey
    Image.fromarray(rgb, mode="RGB").save(tmp_path / "c.png")
    Image.fromarray(np.zeros((8, 8), np.uint8), mode="L").save(tmp_path / "j.png", format="JPEG")
    (tmp_path / "h.txt").write_text("1 2 3")
    for name, fragment in (
        ("c.png", "PNG is not greyscale"),
        ("j.png", "not a PNG file (JPEG)"),
        ("h.txt", "unknown format '.txt': use .npy or .png"),
    ):
        with pytest.raises(FieldValueError) as info:
            _read(tmp_path, name, field="my.map")
        assert _message(info) == ("my.map", fragment), name


@pytest.mark.parametrize(
    ("array", "fragment"),
    [
        (np.zeros((8, 7)), "shape (8, 7): each side must be 8..4096"),
        (np.zeros((7, 30)), "shape (7, 30): each side must be 8..4096"),
        (np.zeros((8, MAX_GRID + 1), np.float32), "shape (8, 4097): each side must be 8..4096"),
        (np.zeros(64), "needs a 2D numeric array, got shape (64,) float64"),
        (np.zeros((8, 8, 2)), "needs a 2D numeric array, got shape (8, 8, 2) float64"),
        (np.full((8, 8), "a"), "needs a 2D numeric array, got shape (8, 8) <U1"),
        (np.full((8, 8), np.inf), "contains NaN or infinite heights"),
    ],
    ids=["narrow", "short", "wide", "1d", "3d", "text", "inf"],
)
def test_bad_arrays_are_refused_with_the_reason(tmp_path: Path, array, fragment) -> None:
    """Shape, type and finiteness checks name the field given and say what is wrong."""
    np.save(tmp_path / "h.npy", array)
    with pytest.raises(FieldValueError) as info:
        _read(tmp_path, "h.npy", field="walk.map")
    assert _message(info) == ("walk.map", fragment)


def test_extreme_but_allowed_shapes_are_read(tmp_path: Path) -> None:
    """8 samples and MAX_GRID samples a side are both accepted."""
    np.save(tmp_path / "h.npy", np.ones((8, MAX_GRID), np.float32))
    assert _read(tmp_path, "h.npy").shape == (8, MAX_GRID)


def test_damaged_file_is_a_field_error_naming_the_file(tmp_path: Path) -> None:
    """A file numpy cannot read is reported on the field, with the file's name."""
    (tmp_path / "h.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(FieldValueError) as info:
        _read(tmp_path, "h.npy", field="f")
    field, msg = _message(info)
    assert field == "f" and msg.startswith("cannot read h.npy: ")
    with pytest.raises(FieldValueError) as info:
        read_heightmap(HeightmapFile(file="gone.npy"), tmp_path)  # the default field
    assert _message(info)[0] == "terrain.heightmap.file"
    np.save(tmp_path / "o.npy", np.full((8, 8), None, dtype=object))  # pickled: refused
    with pytest.raises(FieldValueError) as info:
        _read(tmp_path, "o.npy", field="f")
    assert _message(info)[1].startswith("cannot read o.npy: ")


def test_heightmap_file_fields_are_bounded() -> None:
    """file 1..255 characters, 0 < height_scale <= 1e4, no unknown keys, frozen."""
    HeightmapFile(file="a" * 255, height_scale=1e4)
    for bad in (
        {"file": ""},
        {"file": "a" * 256},
        {"file": "a", "height_scale": 0.0},
        {"file": "a", "height_scale": 1e4 * (1 + 1e-12)},
        {"file": "a", "colour": 1},
        {"file": "a", "height_scale": float("inf")},
    ):
        with pytest.raises(ValidationError):
            HeightmapFile(**bad)
    spec = HeightmapFile(file="a")
    with pytest.raises(ValidationError):
        spec.file = "b"  # type: ignore[misc]
