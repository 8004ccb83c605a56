"""The rover's terrain maps against closed forms: tilted planes, quadratics and sinusoids
(gradient, footprint-smoothed gradient, slope, roughness), distances to hand-placed rocks,
and every feature of `build_terrain` (hills, craters, ramps, rock caps, noise, random rocks)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sim.core.scenario import load_scenario
from sim.kinds.rover.terrain import ROCK_KEEP_OUT, build_terrain, derive
from tests.kinds.rover.rover_cases import rover

NO_ROCKS = np.zeros((0, 3))
# non-square grid, non-unit cell: x spans 46 * 0.3 = 13.8 m, y spans 40 * 0.3 = 12.0 m
NY, NX, RES = 41, 47, 0.3
X, Y = np.meshgrid(np.arange(NX) * RES, np.arange(NY) * RES)
FOOT = 1.2  # smoothing sigma = 0.5 * 1.2 / 0.3 = 2 cells; scipy truncates at 4 sigma
INNER = (slice(10, NY - 10), slice(10, NX - 10))  # beyond the edges' reach
DEEP = (slice(18, NY - 18), slice(18, NX - 18))  # roughness smooths twice: twice the reach


def _kernel(sigma: float) -> np.ndarray:
    """scipy.ndimage's 1D Gaussian weights (truncate 4 sigma), written from its docs."""
    r = int(4.0 * sigma + 0.5)
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    return w / w.sum()


def _gain(k: float, sigma: float, h: float) -> float:
    """How much the Gaussian filter keeps of a sinusoid of wavenumber k (rad/m), cell h."""
    w = _kernel(sigma)
    r = len(w) // 2
    return float(np.sum(w * np.cos(k * h * np.arange(-r, r + 1))))


def _text(body: str, size: str = "[12.0, 8.0]", res: float = 0.25) -> str:
    return (
        f"name: t\nkind: rover\nseed: 3\nterrain: {{size: {size}, resolution: {res}{body}}}\n"
        "start: [2.0, 4.0]\ngoal: [10.0, 4.0]\n"
    )


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return 3 * s**2 - 2 * s**3


# -- derived maps --------------------------------------------------------------------------
@pytest.mark.parametrize(("a", "b"), [(0.4, -0.15), (-0.2, 0.55), (0.0, 0.3)])
def test_tilted_plane_gradients_are_a_and_b(a: float, b: float) -> None:
    """z = a x + b y + c: grad and grad_fp are (a, b), slope atan|(a, b)|, roughness 0."""
    # z = a x + b y + c: grad (a, b) at every node, grad_fp (a, b) away from the edges, the
    # slope atan |(a, b)| and no roughness (a != b so swapped axes show).
    t = derive(a * X + b * Y - 1.5, RES, NO_ROCKS, np.zeros(0), FOOT)
    assert t.grad[..., 0] == pytest.approx(np.full((NY, NX), a), abs=1e-12)
    assert t.grad[..., 1] == pytest.approx(np.full((NY, NX), b), abs=1e-12)
    assert t.grad_fp[INNER][..., 0] == pytest.approx(a, abs=1e-9)
    assert t.grad_fp[INNER][..., 1] == pytest.approx(b, abs=1e-9)
    assert t.slope[INNER] == pytest.approx(math.atan(math.hypot(a, b)), abs=1e-9)
    assert t.roughness[DEEP] == pytest.approx(0.0, abs=1e-7)
    assert t.shape == (NY, NX) and t.extent == pytest.approx((46 * RES, 40 * RES))


def test_quadratic_surface_gradients_follow_the_point() -> None:
    """z = p x^2 + q y^2 + r x y: grad and grad_fp are (2px + ry, 2qy + rx) inside."""
    # z = p x^2 + q y^2 + r x y: central differences and the smoothed map both give
    # (2 p x + r y, 2 q y + r x) inside (smoothing a quadratic only adds a constant).
    p, q, r = 0.05, -0.08, 0.03
    t = derive(p * X**2 + q * Y**2 + r * X * Y, RES, NO_ROCKS, np.zeros(0), FOOT)
    gx, gy = 2 * p * X + r * Y, 2 * q * Y + r * X
    inner = (slice(1, -1), slice(1, -1))
    assert t.grad[inner][..., 0] == pytest.approx(gx[inner], abs=1e-12)
    assert t.grad[inner][..., 1] == pytest.approx(gy[inner], abs=1e-12)
    assert t.grad_fp[INNER][..., 0] == pytest.approx(gx[INNER], abs=1e-9)
    assert t.grad_fp[INNER][..., 1] == pytest.approx(gy[INNER], abs=1e-9)
    assert t.slope[INNER] == pytest.approx(np.arctan(np.hypot(gx, gy))[INNER], abs=1e-9)


@pytest.mark.parametrize(("footprint", "sigma"), [(FOOT, 2.0), (0.6, 1.0), (0.1, 0.5)])
def test_ripples_are_smoothed_over_the_footprint(footprint: float, sigma: float) -> None:
    """z = A sin(kx): grad_fp keeps the filter's gain, roughness its closed form."""
    # z = A sin(k x): the smoothed gradient keeps the filter's gain of it, sigma =
    # max(0.5, footprint / 2 / res) cells; roughness^2 = A^2 (1-g)^2 (1 - g2 cos 2kx) / 2.
    A, k = 0.2, 2 * math.pi / (12 * RES)  # 12 cells a wavelength
    t = derive(A * np.sin(k * X), RES, NO_ROCKS, np.zeros(0), footprint)
    g, g2 = _gain(k, sigma, RES), _gain(2 * k, sigma, RES)
    diff = A * np.cos(k * X) * math.sin(k * RES) / RES  # central difference of A sin(k x)
    assert t.grad[:, 1:-1, 0] == pytest.approx(diff[:, 1:-1], abs=1e-12)
    assert t.grad[..., 1] == pytest.approx(np.zeros((NY, NX)), abs=1e-12)
    assert t.grad_fp[INNER][..., 0] == pytest.approx(g * diff[INNER], abs=1e-9)
    assert t.grad_fp[INNER][..., 1] == pytest.approx(0.0, abs=1e-12)
    rough2 = A**2 * (1 - g) ** 2 * (1 - g2 * np.cos(2 * k * X)) / 2
    assert t.roughness[DEEP] == pytest.approx(np.sqrt(rough2[DEEP]), rel=1e-6, abs=1e-12)
    if sigma == 2.0:  # the filter is the Gaussian of the lecture: gain exp(-k^2 s^2 / 2)
        assert g == pytest.approx(math.exp(-0.5 * (k * sigma * RES) ** 2), rel=1e-3)


def test_ripples_along_y_are_smoothed_along_y() -> None:
    """z = A cos(k y) on the non-square grid: only the y gradient, with the filter's gain."""
    A, k = 0.15, 2 * math.pi / (10 * RES)
    t = derive(A * np.cos(k * Y), RES, NO_ROCKS, np.zeros(0), FOOT)
    g = _gain(k, 2.0, RES)
    diff = -A * np.sin(k * Y) * math.sin(k * RES) / RES
    assert t.grad_fp[INNER][..., 1] == pytest.approx(g * diff[INNER], abs=1e-9)
    assert t.grad_fp[..., 0] == pytest.approx(np.zeros((NY, NX)), abs=1e-12)
    assert t.slope[INNER] == pytest.approx(np.arctan(np.abs(g * diff))[INNER], abs=1e-9)


def test_clearance_is_the_distance_to_the_nearest_rock_edge() -> None:
    """Hand-placed rocks: clearance min |p - c| - r, its gradient the unit vector away."""
    # Three hand-placed rocks: clearance = min |p - c| - r at every node, its gradient the
    # unit vector from the nearest rock's centre, zero at a centre; the cap heights kept.
    rocks = np.array([[2.1, 2.0, 0.5], [8.0, 6.05, 0.8], [5.0, 4.0, 0.3]])  # last on a node? no
    rocks[2, :2] = (4.8, 3.9)  # exactly on node (16, 13)
    t = derive(np.zeros((NY, NX)), RES, rocks, [0, 1, 2], FOOT)  # caps as given, as floats
    d = np.stack([np.hypot(X - cx, Y - cy) - r for cx, cy, r in rocks])
    nearest = d.argmin(axis=0)
    assert t.clearance == pytest.approx(d.min(axis=0), abs=1e-12)
    c = rocks[nearest, :2]
    v = np.stack([X - c[..., 0], Y - c[..., 1]], axis=-1)
    n = np.linalg.norm(v, axis=-1)
    unit = np.where(n[..., None] > 0, v / np.where(n > 0, n, 1.0)[..., None], 0.0)
    assert t.clearance_grad == pytest.approx(unit, abs=1e-12)
    assert np.array_equal(t.clearance_grad[13, 16], [0.0, 0.0]) and t.clearance[13, 16] == -0.3
    assert t.rock_height.dtype == float and list(t.rock_height) == [0.0, 1.0, 2.0]
    assert t.clearance_grad.shape == (NY, NX, 2) and t.clearance_grad.dtype == float
    assert np.array_equal(t.rocks, rocks) and t.footprint == FOOT and t.resolution == RES
    pts = np.random.default_rng(0).uniform(0, 9, (4, 5, 2))
    exact = np.stack([np.linalg.norm(pts - rk[:2], axis=-1) - rk[2] for rk in rocks]).min(0)
    assert t.rock_clearance(pts) == pytest.approx(exact, abs=1e-12)


def test_clearance_without_rocks_or_with_a_far_rock_is_capped() -> None:
    """No rock or a far one: clearance capped at 10x the grid's diagonal."""
    # No rocks: clearance 10x the grid's diagonal everywhere, no direction; a rock far off
    # the map is capped at the same; `rock_clearance` is inf without rocks.
    big = 10 * math.hypot(NX * RES, NY * RES)
    t = derive(np.zeros((NY, NX)), RES, NO_ROCKS, np.zeros(0), FOOT)
    assert np.all(t.clearance == big) and np.all(t.clearance_grad == 0.0)
    assert t.clearance_grad.shape == (NY, NX, 2)
    assert t.rock_clearance(np.zeros((3, 2))).tolist() == [math.inf] * 3
    assert t.rock_clearance(np.zeros((4, 5, 2))).shape == (4, 5)
    far = derive(np.zeros((NY, NX)), RES, np.array([[1e4, 3.0, 1.0]]), np.ones(1), FOOT)
    assert np.all(far.clearance == big)
    assert far.clearance_grad[..., 0] == pytest.approx(np.full((NY, NX), -1.0), abs=1e-6)


def test_terrain_frame_and_sampler_channels() -> None:
    """xs, ys, inside() with its pad (edges inclusive) and the sampler's channel order."""
    rng = np.random.default_rng(4)
    z = rng.normal(size=(NY, NX))
    t = derive(z, RES, np.array([[5.0, 5.0, 0.5]]), np.ones(1), FOOT)
    assert t.xs == pytest.approx(np.arange(NX) * RES) and t.ys == pytest.approx(np.arange(NY) * RES)
    sx, sy = 46 * RES, 40 * RES
    pts = np.array(
        [[0.0, 0.0], [sx, sy], [-1e-9, 1.0], [1.0, sy + 1e-9], [sx + 1e-9, 1.0], [1.0, -1e-9]]
    )
    assert t.inside(pts).tolist() == [True, True, False, False, False, False]
    padded = np.array([[0.5, 0.5], [sx - 0.5, sy - 0.5], [0.49, 3.0], [3.0, sy - 0.49]])
    assert t.inside(padded, pad=0.5).tolist() == [True, True, False, False]
    assert t.inside(np.array([[sx - 0.49, 3.0], [3.0, 0.49]]), pad=0.5).tolist() == [False] * 2
    nodes = np.array([[3 * RES, 7 * RES], [20 * RES, 2 * RES]])
    got = t.sampler("slope", "grad", "heights")(nodes)
    for row, (i, j) in zip(got, [(3, 7), (20, 2)], strict=True):
        want = [t.slope[j, i], *t.grad[j, i], z[j, i]]
        assert row == pytest.approx(want, abs=1e-5)


# -- built terrains ------------------------------------------------------------------------
def test_flat_terrain_has_no_relief_and_the_rovers_footprint() -> None:
    """Nothing asked for: flat, no rocks, smoothing over wheelbase + two wheel radii."""
    cfg = rover(_text(""))
    t = build_terrain(cfg)
    assert t.shape == (33, 49) and np.all(t.heights == 0.0) and t.rocks.shape == (0, 3)
    assert t.footprint == pytest.approx(cfg.rover.wheelbase + 2 * cfg.rover.wheel_radius)
    assert build_terrain(rover(_text(", footprint: 0.7"))).footprint == 0.7


def test_placed_hill_crater_and_rock_have_their_closed_forms() -> None:
    """A hill s exp(-(d/R)^2), a crater with its rim, a rock's spherical cap, added up."""
    body = (
        ", features: [{type: hill, center: [3.0, 5.0], radius: 2.0, size: 0.8},"
        " {type: crater, center: [8.5, 3.0], radius: 1.5, size: 0.4, rim: 0.5},"
        " {type: hill, center: [9.0, 7.0], radius: 1.0, size: 0.3}]"
    )
    cfg = rover(
        _text(body).replace(
            "start:",
            "rocks: {fixed: [{center: [6.0, 6.5], radius: 0.7}], height_ratio: 0.8}\nstart:",
        )
    )
    t = build_terrain(cfg)
    Xg, Yg = np.meshgrid(np.arange(49) * 0.25, np.arange(33) * 0.25)
    hill = 0.8 * np.exp(-((Xg - 3) ** 2 + (Yg - 5) ** 2) / 4.0)
    hill += 0.3 * np.exp(-((Xg - 9) ** 2 + (Yg - 7) ** 2) / 1.0)
    s = np.hypot(Xg - 8.5, Yg - 3.0) / 1.5
    crater = 0.4 * (0.5 * np.exp(-(((s - 1) / 0.3) ** 2)) - np.clip(1 - s**2, 0, None) ** 2)
    cap = 0.56 * np.sqrt(np.clip(1 - ((Xg - 6) ** 2 + (Yg - 6.5) ** 2) / 0.49, 0, None))
    assert t.heights == pytest.approx(hill + crater + cap, abs=1e-12)
    assert t.rocks.tolist() == [[6.0, 6.5, 0.7]] and t.rock_height == pytest.approx([0.56])


@pytest.mark.parametrize(
    ("start", "end", "width", "height"),
    [((2.0, 2.0), (8.0, 2.0), 2.0, 0.5), ((10.0, 6.5), (4.0, 1.5), 6.0, -0.7)],
    ids=["east", "south-west"],
)
def test_ramp_rises_smoothly_along_and_fades_across(start, end, width, height) -> None:
    """Rise h * smoothstep(along) * smoothstep(across edge), none behind the start."""
    body = (
        f", ramps: [{{start: {list(start)}, end: {list(end)}, width: {width}, height: {height}}}]"
    )
    t = build_terrain(rover(_text(body)))
    Xg, Yg = np.meshgrid(np.arange(49) * 0.25, np.arange(33) * 0.25)
    a, e = np.array(start), np.array(end) - np.array(start)
    rel = np.stack([Xg - a[0], Yg - a[1]], axis=-1)
    along = rel @ e / (e @ e)
    across = np.abs(e[0] * rel[..., 1] - e[1] * rel[..., 0]) / np.linalg.norm(e)
    edge = min(1.0, width / 4)
    side = _smoothstep((width / 2 - across) / edge + 0.5)
    want = height * _smoothstep(along) * side * (along >= 0)
    assert t.heights == pytest.approx(want, abs=1e-12)
    assert np.abs(t.heights).max() == pytest.approx(abs(height), rel=0.05)


def test_random_hills_are_gaussians_of_the_given_ranges() -> None:
    """A random hill is exactly a Gaussian with centre on the map, sizes in range."""
    # One random hill per seed on a 24 x 8 map: log z is exactly a round paraboloid whose
    # centre lies on the map and whose radius and height lie in their ranges.
    for seed in range(10):
        text = _text(", hills: {count: 1, size: [0.4, 1.0], radius: [2.0, 3.5]}", "[24.0, 8.0]")
        t = build_terrain(rover(text.replace("seed: 3", f"seed: {seed}")))
        Xg, Yg = np.meshgrid(t.xs, t.ys)
        A = np.column_stack([(Xg**2 + Yg**2).ravel(), Xg.ravel(), Yg.ravel(), np.ones(Xg.size)])
        coef, *_ = np.linalg.lstsq(A, np.log(t.heights.ravel()), rcond=None)
        assert A @ coef == pytest.approx(np.log(t.heights.ravel()), abs=1e-8)
        radius = math.sqrt(-1 / coef[0])
        cx, cy = coef[1] * radius**2 / 2, coef[2] * radius**2 / 2
        size = math.exp(coef[3] + (cx**2 + cy**2) / radius**2)
        assert 2.0 <= radius <= 3.5 and 0.4 <= size <= 1.0, seed
        assert 0.0 <= cx <= 24.0 and 0.0 <= cy <= 8.0, (seed, cx, cy)


def test_random_craters_have_their_depth_and_a_quarter_rim() -> None:
    """A random crater is size deep at its centre with a rim a quarter of that high."""
    for seed in range(4):
        text = _text(", craters: {count: 1, size: [0.5, 0.9], radius: [2.5, 3.0]}", res=0.05)
        t = build_terrain(rover(text.replace("seed: 3", f"seed: {seed}")))
        depth = -t.heights.min()
        assert 0.5 * 0.99 <= depth <= 0.9
        assert t.heights.max() / depth == pytest.approx(0.25, rel=0.02)


@pytest.mark.parametrize(("wavelength", "sigma"), [(1.0, 2.0), (2.0, 4.0), (0.1, 0.5)])
def test_roughness_noise_has_the_rms_and_the_correlation_length(wavelength, sigma) -> None:
    """Roughness noise has the amplitude as rms and the wavelength's correlation."""
    # White noise smoothed over sigma = max(0.5, wavelength / 2 / res) cells, scaled to the
    # amplitude rms: its mean square step between neighbours is 2 (1 - rho(1)) of the variance.
    text = _text(f", roughness: {{amplitude: 0.05, wavelength: {wavelength}}}", "[30.0, 20.0]")
    t = build_terrain(rover(text))
    z = t.heights
    assert z.std() == pytest.approx(0.05, rel=1e-9)
    w = _kernel(sigma)
    rho = float(np.sum(w[1:] * w[:-1]) / np.sum(w * w))
    steps = np.concatenate([np.diff(z, axis=1).ravel(), np.diff(z, axis=0).ravel()])
    assert np.mean(steps**2) / z.var() == pytest.approx(2 * (1 - rho), rel=0.1)


def test_random_rocks_keep_clear_of_start_and_goal_and_inside_the_map() -> None:
    """Random rocks: in range, on the map, just clear of start and goal."""
    # Fixed rocks first, then `count` drawn: radii in range, inside the 12 x 8 map by their
    # radius, each at least reach + clearance + ROCK_KEEP_OUT from start and goal (and some
    # come close to that line: the keep-out is not stricter than that).
    text = _text("").replace(
        "start:",
        "rocks: {fixed: [{center: [6.0, 1.0], radius: 0.4}],"
        " random: {count: 150, radius: [0.3, 0.6]}}\nstart:",
    )
    cfg = rover(text)
    t = build_terrain(cfg)
    assert len(t.rocks) == 151 and t.rocks[0].tolist() == [6.0, 1.0, 0.4]
    r = t.rocks[1:, 2]
    assert np.all((r >= 0.3) & (r <= 0.6)) and r.min() < 0.33 and r.max() > 0.57
    c = t.rocks[1:, :2]
    assert np.all((c[:, 0] >= r) & (c[:, 0] <= 12 - r) & (c[:, 1] >= r) & (c[:, 1] <= 8 - r))
    assert c[:, 0].max() > 10.5 and c[:, 1].max() > 6.5  # x spreads over 12 m, y over 8 m
    keep = cfg.rover.footprint_radius + cfg.rover.clearance + ROCK_KEEP_OUT
    ends = np.array([cfg.start, cfg.goal])
    slack = np.linalg.norm(c[:, None] - ends[None], axis=-1).min(axis=1) - r - keep
    assert slack.min() >= 0.0 and slack.min() < 0.15
    assert t.rock_height == pytest.approx(cfg.rocks.height_ratio * t.rocks[:, 2])


def test_rocks_that_cannot_be_placed_are_left_out() -> None:
    """A map too small to keep rocks clear of start and goal: fewer rocks, no endless loop."""
    text = _text("", "[3.2, 3.2]").replace("[2.0, 4.0]", "[1.0, 1.6]")
    text = text.replace("[10.0, 4.0]", "[2.2, 1.6]")
    text = text.replace("start:", "rocks: {random: {count: 5, radius: [0.3, 0.4]}}\nstart:")
    t = build_terrain(rover(text))
    assert len(t.rocks) == 0


def test_random_hills_spread_over_the_whole_map_and_ranges() -> None:
    """Random hill centres, radii and heights spread over their whole ranges."""
    # 60 seeds of one hill on a coarse 24 x 8 map: fitted centres reach every edge of the
    # map and radii and heights both ends of their ranges (uniform draws over all of them).
    fits = []
    for seed in range(60):
        text = _text(
            ", hills: {count: 1, size: [0.4, 1.0], radius: [2.0, 3.5]}", "[24.0, 8.0]", 1.0
        )
        t = build_terrain(rover(text.replace("seed: 3", f"seed: {seed}")))
        Xg, Yg = np.meshgrid(t.xs, t.ys)
        A = np.column_stack([(Xg**2 + Yg**2).ravel(), Xg.ravel(), Yg.ravel(), np.ones(Xg.size)])
        coef, *_ = np.linalg.lstsq(A, np.log(t.heights.ravel()), rcond=None)
        radius = math.sqrt(-1 / coef[0])
        cx, cy = coef[1] * radius**2 / 2, coef[2] * radius**2 / 2
        fits.append((cx, cy, radius, math.exp(coef[3] + (cx**2 + cy**2) / radius**2)))
    cx, cy, radius, size = np.array(fits).T
    assert cx.min() < 1.0 and cx.max() > 22.5 and cy.min() < 0.5 and cy.max() > 7.5
    assert cx.min() >= 0 and cx.max() <= 24 and cy.min() >= 0 and cy.max() <= 8
    assert radius.min() < 2.1 and radius.max() > 3.4 and size.min() < 0.45 and size.max() > 0.95


def test_heightmap_file_is_the_base_the_features_are_added_to(tmp_path: Path) -> None:
    """A heightmap file is the base features add to, unchanged by building."""
    # Heights from a .npy file (scaled) plus a placed hill; the file's array is not changed
    # by building, so a second build gives the same terrain.
    base = np.random.default_rng(13).normal(0, 0.1, (30, 40))
    np.save(tmp_path / "h.npy", base)
    (tmp_path / "s.yaml").write_text(
        "name: t\nkind: rover\nseed: 3\nterrain: {heightmap: {file: h.npy, height_scale: 2.0},"
        " resolution: 0.25, features: [{type: hill, center: [5.0, 3.5], radius: 1.5, size: 0.5}]}"
        "\nstart: [2.0, 3.5]\ngoal: [8.0, 3.5]\n"
    )
    cfg = load_scenario(tmp_path / "s.yaml")
    Xg, Yg = np.meshgrid(np.arange(40) * 0.25, np.arange(30) * 0.25)
    want = 2.0 * base + 0.5 * np.exp(-((Xg - 5) ** 2 + (Yg - 3.5) ** 2) / 1.5**2)
    first = build_terrain(cfg)
    assert first.heights == pytest.approx(want, abs=1e-12)
    assert cfg.heightmap == pytest.approx(2.0 * base, abs=1e-12)
    assert np.array_equal(build_terrain(cfg).heights, first.heights)


def _smooth_nearest(z: np.ndarray, sigma: float) -> np.ndarray:
    """The Gaussian filter with the edge values repeated outward (scipy's mode "nearest"),
    written out: pad by the kernel's half width, convolve rows, then columns."""
    w = _kernel(sigma)
    r = len(w) // 2
    p = np.pad(z, r, mode="edge")
    rows = sum(w[k] * p[:, k : k + p.shape[1] - 2 * r] for k in range(len(w)))
    return sum(w[k] * rows[k : k + rows.shape[0] - 2 * r] for k in range(len(w)))


def test_smoothed_maps_of_random_heights_match_the_filter_up_to_the_edges() -> None:
    """Random heights: grad_fp, slope, roughness at every node from a hand-written filter."""
    # Random heights: grad_fp, slope and roughness at every node (edges included) from a
    # hand-written filter that repeats the edge heights outward.
    z = np.random.default_rng(14).normal(0, 0.2, (NY, NX))
    t = derive(z, RES, NO_ROCKS, np.zeros(0), FOOT)
    smooth = _smooth_nearest(z, 2.0)
    gy, gx = np.gradient(smooth, RES)
    assert t.grad_fp[..., 0] == pytest.approx(gx, abs=1e-9)
    assert t.grad_fp[..., 1] == pytest.approx(gy, abs=1e-9)
    assert t.slope == pytest.approx(np.arctan(np.hypot(gx, gy)), abs=1e-9)
    rough = np.sqrt(_smooth_nearest((z - smooth) ** 2, 2.0))
    assert t.roughness == pytest.approx(rough, abs=1e-9)


def test_ramp_and_roughness_add_onto_the_features() -> None:
    """A hill, then a ramp, then noise of rms 0.03: heights less hill and ramp are the noise."""
    body = (
        ", features: [{type: hill, center: [4.0, 4.0], radius: 2.0, size: 0.5}],"
        " ramps: [{start: [6.0, 2.0], end: [11.0, 2.0], width: 2.0, height: 0.4}],"
        " roughness: {amplitude: 0.03, wavelength: 0.5}"
    )
    t = build_terrain(rover(_text(body)))
    Xg, Yg = np.meshgrid(t.xs, t.ys)
    hill = 0.5 * np.exp(-((Xg - 4) ** 2 + (Yg - 4) ** 2) / 4.0)
    across = _smoothstep((1.0 - np.abs(Yg - 2.0)) / 0.5 + 0.5)
    ramp = 0.4 * _smoothstep((Xg - 6.0) / 5.0) * across * (Xg >= 6.0)
    noise = t.heights - hill - ramp
    assert noise.std() == pytest.approx(0.03, rel=1e-9) and abs(noise.mean()) < 0.01


def test_without_random_relief_the_rocks_are_the_generators_first_draws() -> None:
    """Without random relief the rocks are the seeded Generator's first draws."""
    # No hills, craters or noise (amplitude 0): nothing draws before the rocks, so they
    # are those of the scenario's Generator fresh from its seed.
    from sim.kinds.rover.terrain import _rocks

    text = _text(", roughness: {amplitude: 0.0}").replace(
        "start:", "rocks: {random: {count: 4, radius: [0.3, 0.5]}}\nstart:"
    )
    cfg = rover(text)
    fresh = _rocks(cfg, np.random.default_rng(cfg.seed))
    assert len(fresh) == 4 and np.array_equal(build_terrain(cfg).rocks, fresh)
