"""The rover's objectives f1..f4 against closed forms (polylines on random heights, circles,
corners, a straight climb term by term) and symmetry: a west- or south-bound path on the
mirrored terrain scores as the east- or north-bound one.

Formulas assumed (the model as it stands, see `objectives` and `quasistatic`): per segment l
of 3D length L_l, f1 += L_l max(rho, 1/rho), f2 += L_l max_i |T_i| / max(N_i, 1e-3 m g),
f3 += c_P sum_i (T_i + C_rr N_i)^2 L_l / v with c_P = M_R g_m^2 r^2 / K_t^2, f4 += L_l. The
curvature of segment l is the heading change from segment l - h to l + h over the arc between
their midpoints, h = max(1, round(turn_length / (2 piece))). On level ground turning at kappa
(unsaturated, |kappa v x / zone| < 1) the sides push -+ b 0.4 with
b = mu (W / 6) kappa v sum x^2 / (zone sum y^2), so |T| / N = mu kappa v sum x^2 0.4 /
(zone sum y^2) = 10 kappa / 3 with the default rover, and a saturated turn gives 2 / 3.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from sim.kinds.rover.objectives import UNITS, PathEvaluator, resample
from sim.kinds.rover.quasistatic import Stance
from sim.kinds.rover.terrain import derive
from tests.kinds.rover.rover_cases import FLAT, rover
from tests.kinds.rover.test_rover_friction_circle_reference import skid_on_level_ground

#: the formulas here are the model's on a path's own segments (`rover.yaw_model: path`); the
#: follower's rollout is tested in test_rover_rollout_reference.py
PATH = {"rover.yaw_model": "path"}


@pytest.fixture
def flat():
    return rover(FLAT, **PATH)


W = 39.0 * 9.81
CG = 0.15 + 30.0 * 0.25 / 39.0
X = np.array([0.5, 0.5, 0.0, 0.0, -0.5, -0.5])
Y = np.array([0.4, -0.4, 0.4, -0.4, 0.4, -0.4])
C_P = 0.5 / 3600 * 0.0225 / 0.0009  # M_R g_m^2 r^2 / K_t^2 of the default motor
SCRUB = 0.8 * 1.0 * 1.0 * 0.4 / (0.1 * 0.96)  # |T| / N per unit curvature, unsaturated
SWAP = [1, 0, 3, 2, 5, 4]  # left <-> right


MOTOR = 18.0 / 13.0 / 0.15**2  # N s/m: max torque / max speed / r^2


def _shares(N: np.ndarray) -> np.ndarray:
    """Each wheel's part of its side's traction going straight: its tyre (mu N / zone) in
    series with its motor, over the side's sum."""
    k = 0.8 * N / 0.1
    g = k * MOTOR / (k + MOTOR)
    return g / np.where(Y > 0, g[0::2].sum(), g[1::2].sum())


def _evaluator(cfg, z: np.ndarray, res: float, rocks=None) -> PathEvaluator:
    rocks = np.zeros((0, 3)) if rocks is None else np.asarray(rocks, float)
    t = derive(z, res, rocks, 0.6 * rocks[:, 2], 1.0)
    return PathEvaluator(t, cfg)


def _flat(cfg, n: int = 81, res: float = 0.2) -> PathEvaluator:
    return _evaluator(cfg, np.zeros((n, n)), res)


def _one(ev: PathEvaluator, path: np.ndarray, piece: float | None = None) -> np.ndarray:
    return ev.evaluate(path[None], np.array([len(path)]), piece).F[0]


def _rough(seed: int, n: int = 81) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return ndimage.gaussian_filter(rng.standard_normal((n, n)), 4.0) * 3.0


def _wiggle(seed: int) -> np.ndarray:
    """An east-bound path whose heading crosses 0 several times."""
    rng = np.random.default_rng(seed)
    x = np.linspace(2.0, 13.0, 45)
    y = 8.0 + 0.8 * np.sin(1.3 * x) + rng.normal(0.0, 0.03, len(x))
    return np.column_stack([x, y])


# -- f4 and the segments ------------------------------------------------------------------
def test_f4_of_a_polyline_on_random_heights_through_grid_nodes(flat) -> None:
    """Vertices on grid nodes (heights exact): f4 = sum sqrt(dxy^2 + dz^2), length_xy = sum dxy,
    for moves in every direction, west and south included."""
    res = 0.2
    z = _rough(3)
    ev = _evaluator(flat, z, res)
    rng = np.random.default_rng(4)
    ij = [np.array([40, 40])]
    for _ in range(14):
        ij.append(np.clip(ij[-1] + rng.integers(-4, 5, 2), 10, 70))
    ij = np.array(ij)
    path = ij[:, ::-1] * res  # (i, j) -> x = i res, y = j res; ij holds (j, i)
    h = z[ij[:, 0], ij[:, 1]]
    dxy = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = dxy > 0
    m = ev.evaluate(path[None], np.array([len(path)]))
    assert m.F[0, 3] == pytest.approx(np.sum(np.hypot(dxy, np.diff(h))[keep]), rel=1e-12)
    assert m.length_xy[0] == pytest.approx(dxy.sum(), rel=1e-12)
    assert m.objective("f4")[0] == m.F[0, 3] and m.objective("f1")[0] == m.F[0, 0]
    assert list(UNITS) == ["f1", "f2", "f3", "f4"] and UNITS["f3"] == "J"


def test_padded_paths_score_only_their_valid_points(flat) -> None:
    """Several straight paths padded with far-away junk: each scores its own length only, and
    the rock-gap and tilt constraints ignore the padding."""
    ev = _evaluator(flat, np.zeros((81, 81)), 0.2, rocks=[[14.0, 14.0, 1.0]])
    S = 12
    paths = np.full((3, S, 2), 15.0)  # junk on the rock
    n = np.array([5, 12, 2])
    for p, k in enumerate(n):
        paths[p, :k] = np.column_stack([np.linspace(2.0, 2.0 + (k - 1) * 0.5, k), np.full(k, 3.0)])
    m = ev.evaluate(paths, n)
    lengths = (n - 1) * 0.5
    assert m.F[:, 3] == pytest.approx(lengths) and m.length_xy == pytest.approx(lengths)
    assert m.F[:, 0] == pytest.approx(lengths)  # level and straight: rho = 1
    assert m.F[:, 1] == pytest.approx(np.zeros(3), abs=1e-12)
    assert m.F[:, 2] == pytest.approx(C_P * lengths * (0.01 * W) ** 2 / 6)
    assert m.max_tilt == pytest.approx(np.zeros(3), abs=1e-12)
    reach = math.hypot(0.5, 0.4) + 0.15
    far = np.array([2.0 + (k - 1) * 0.5 for k in n])  # nearest valid point to the rock
    expect = np.hypot(14.0 - far, 11.0) - 1.0 - reach
    assert m.min_gap == pytest.approx(expect, rel=1e-3)


def test_a_single_point_path_scores_nothing(flat) -> None:
    """A path of one point: no segments, all objectives 0, the gap at that point."""
    ev = _evaluator(flat, np.zeros((81, 81)), 0.2, rocks=[[10.0, 4.0, 1.0]])
    m = ev.evaluate(np.array([[[4.0, 4.0]]]), np.array([1]))
    assert m.F[0] == pytest.approx(np.zeros(4)) and m.length_xy[0] == 0.0
    reach = math.hypot(0.5, 0.4) + 0.15
    assert m.min_gap[0] == pytest.approx(6.0 - 1.0 - reach)


def test_min_gap_is_the_nearest_rock_edge_less_the_reach(flat) -> None:
    """Grid-node points along y = 6: the gap to a rock at (6, 8.2), radius 0.5, is 1.7 m less
    the rover's reach, at the point (6, 6)."""
    ev = _evaluator(flat, np.zeros((81, 81)), 0.2, rocks=[[6.0, 8.2, 0.5]])
    path = np.column_stack([np.arange(2.0, 10.01, 0.4), np.full(21, 6.0)])
    reach = math.hypot(0.5, 0.4) + 0.15
    assert ev.evaluate(path[None], np.array([21])).min_gap[0] == pytest.approx(1.7 - reach)


# -- circles and corners ------------------------------------------------------------------
def _polygon(n: int, R: float, c=(8.0, 8.0), turns: float = 1.0, sign: float = 1.0):
    a = sign * np.linspace(0.0, 2 * math.pi * turns, n + 1)
    return np.column_stack([c[0] + R * np.cos(a), c[1] + R * np.sin(a)])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_circle_on_level_ground_against_the_closed_form(flat, sign: float) -> None:
    """A regular 96-gon of radius 6 (either way round): every segment's curvature is
    (2 pi / n) / chord, the total turn 2 pi; f4 = n chord ~ 2 pi R, f1 = f4, f2 = f4 10 kappa / 3,
    f3 = c_P f4 ((C_rr W)^2 / 6 + 6 (0.4 b)^2) / v."""
    n, R = 96, 6.0
    ev = _flat(flat)
    path = _polygon(n, R, sign=sign)
    chord = 2 * R * math.sin(math.pi / n)
    seg = ev.segments(path[None], np.array([n + 1]), 0.25)
    kappa = sign * (2 * math.pi / n) / chord
    assert seg.kappa[0] == pytest.approx(np.full(n, kappa), rel=1e-9)
    assert float(np.sum(seg.kappa[0] * seg.L[0])) == pytest.approx(sign * 2 * math.pi)
    got = _one(ev, path)
    length = n * chord
    assert length == pytest.approx(2 * math.pi * R, rel=1e-3)
    # the end wheels' slip vector (T zone / F, kappa v x) leaves the zone: their forces lie
    # on the friction circle (worked in the friction-circle tests' skid_on_level_ground)
    T, _ = skid_on_level_ground(kappa)
    f3 = C_P * length * float(np.sum((T + 0.01 * W / 6) ** 2))
    assert got[1:] == pytest.approx([length * np.abs(T).max() / (W / 6), f3, length], rel=1e-6)
    # the middle wheels grip a little more than the scrubbing ends: f1 just above f4
    assert length < got[0] < 1.01 * length


def test_a_half_circle_arc_going_west_and_tight(flat) -> None:
    """A tight half circle (R = 2, saturated scrub): f2 = f4 2/3, whichever way it is driven."""
    n, R = 40, 2.0
    ev = _flat(flat)
    arc = _polygon(n, R, turns=0.5)  # from (10, 8) round the north to (6, 8): heading west
    chord = 2 * R * math.sin(math.pi / (2 * n))
    for path in (arc, arc[::-1]):
        F = _one(ev, path)
        assert F[3] == pytest.approx(n * chord)
        # the scrubbing end wheels grip less (tyre mu N / |u| in series with the motor), so
        # each side's middle wheel drives hardest and spins slowest: f1 > f4; the friction
        # circle keeps f2 below the scrub added on top of the tractions (2/3 per m)
        assert n * chord < F[0] and 0.3 * n * chord < F[1] < n * chord * 0.4 * 2 * 0.8 / 0.96
    assert _one(ev, arc[::-1]) == pytest.approx(_one(ev, arc), rel=1e-9)


@pytest.mark.parametrize(
    ("turn", "spacing"), [(math.pi / 2, 0.25), (-math.pi / 2, 0.1), (math.pi / 3, 0.5)]
)
def test_a_corner_turns_over_turn_length_however_finely_cut(flat, turn, spacing) -> None:
    """East then turning by `turn` at (5, 4): the 2h segments around the corner carry
    kappa = turn / (2 h spacing) (h = 1 at 0.5 m pieces), the others none; the corner path
    second in a padded batch after a straight one."""
    ev = _flat(flat)
    k = round(3.0 / spacing)
    leg1 = np.column_stack([2.0 + spacing * np.arange(k + 1), np.full(k + 1, 4.0)])
    d = np.array([math.cos(turn), math.sin(turn)])
    leg2 = leg1[-1] + spacing * np.arange(1, k + 1)[:, None] * d
    path = np.vstack([leg1, leg2])
    batch = np.stack([np.vstack([leg1, np.full((k, 2), 7.0)]), path])
    seg = ev.segments(batch, np.array([k + 1, len(path)]), spacing)
    h = max(1, round(1.0 / (2 * spacing)))
    expect = np.zeros(2 * k)
    expect[k - h : k + h] = turn / (2 * h * spacing)
    assert seg.kappa[1] == pytest.approx(expect, abs=1e-9)
    assert seg.kappa[0] == pytest.approx(np.zeros(2 * k), abs=1e-12)
    assert seg.mid[1, 0] == pytest.approx(path[0] + [spacing / 2, 0.0])
    assert seg.e[1, -1] == pytest.approx(d)


def test_a_turn_at_either_end_is_taken_over_the_segments_there(flat) -> None:
    """Eight segments east then one north (0.25 m each, h = 2): the last three see the turn
    over arcs of 1, 0.75, 0.5 m; driven backwards (south first, then west) the first three."""
    ev = _flat(flat)
    east = np.column_stack([2.0 + 0.25 * np.arange(9), np.full(9, 4.0)])
    path = np.vstack([east, east[-1] + [0.0, 0.25]])
    q = math.pi / 2
    seg = ev.segments(path[None], np.array([10]), 0.25)
    assert seg.kappa[0] == pytest.approx([0.0] * 6 + [q, q / 0.75, q / 0.5], abs=1e-9)
    seg = ev.segments(path[::-1][None], np.array([10]), 0.25)
    assert seg.kappa[0] == pytest.approx([-q / 0.5, -q / 0.75, -q] + [0.0] * 6, abs=1e-9)


def test_a_gentle_corner_scores_its_scrub_at_the_piece_length_asked(flat) -> None:
    """A 0.1 rad corner cut at 0.1 m: with piece 0.1 (h = 5) ten segments turn at 0.1 / m
    (unsaturated: f2 = 1 m x 0.1 x 10/3); at the default piece 0.25 (h = 2) four turn at
    0.25 / m, saturated: f2 = 0.4 m x 2/3."""
    ev = _flat(flat)
    leg1 = np.column_stack([2.0 + 0.1 * np.arange(31), np.full(31, 4.0)])
    d = np.array([math.cos(0.1), math.sin(0.1)])
    path = np.vstack([leg1, leg1[-1] + 0.1 * np.arange(1, 31)[:, None] * d])
    assert _one(ev, path, 0.1)[1] == pytest.approx(1.0 * 0.1 * SCRUB)
    assert 0.1 < _one(ev, path)[1] < 0.4 * 0.4 * 2 * 0.8 / 0.96  # saturated, on the circle


def test_a_repeated_point_at_a_corner_keeps_its_turn(flat) -> None:
    """A corner whose vertex is repeated (a zero-length segment) turns as the plain corner:
    the heading change is taken across the empty segment."""
    ev = _flat(flat)
    leg1 = np.column_stack([2.0 + 0.25 * np.arange(13), np.full(13, 4.0)])
    path = np.vstack([leg1, leg1[-1] + 0.25 * np.arange(1, 13)[:, None] * [0.0, 1.0]])
    doubled = np.insert(path, 12, path[12], axis=0)
    m = ev.evaluate(doubled[None], np.array([len(doubled)]))
    got = m.F[0]
    assert got == pytest.approx(_one(ev, path), rel=1e-12)
    assert m.length_xy[0] == pytest.approx(6.0)
    padded = np.vstack([path[:1], path[:1], path, np.full((3, 2), 9.0)])
    m = ev.evaluate(padded[None], np.array([len(path) + 2]))
    assert m.F[0] == pytest.approx(got, rel=1e-12) and m.length_xy[0] == pytest.approx(6.0)


def test_a_repeated_point_on_a_straight_path_changes_nothing(flat) -> None:
    """A zero-length segment is no segment: f1..f4 of the straight path."""
    ev = _flat(flat)
    path = np.column_stack([np.linspace(2.0, 8.0, 13), np.full(13, 3.0)])
    twice = np.insert(path, 5, path[5], axis=0)
    got = _one(ev, twice)
    assert got == pytest.approx([6.0, 0.0, C_P * 6.0 * (0.01 * W) ** 2 / 6, 6.0], abs=1e-12)


def test_each_segment_is_the_stance_at_its_midpoint(flat) -> None:
    """Random heights: segment l's contributions are the model's stance at the midpoint
    (p_l + p_l+1) / 2, heading along p_l+1 - p_l, at the segment's curvature, over L_l."""
    z = _rough(51)
    ev = _evaluator(flat, z, 0.2)
    assert ev.terrain.heights is z
    path = _wiggle(52)[::-1]  # west-bound
    prof = ev.profile(path)
    seg = ev.segments(path[None], np.array([len(path)]), 0.25)
    d = np.diff(path, axis=0)
    e = d / np.linalg.norm(d, axis=1)[:, None]
    st = ev.model.stance(0.5 * (path[1:] + path[:-1]), e, seg.kappa[0])
    length = prof["L"]
    assert length == pytest.approx(np.hypot(np.linalg.norm(d, axis=1), np.diff(prof["z"])))
    assert prof["N"] == pytest.approx(st.N) and prof["T"] == pytest.approx(st.T)
    floor = 1e-3 * W
    per = prof["per_segment"]
    ratio = np.max(np.abs(st.T) / np.maximum(st.N, floor), axis=1)
    assert per[:, 1] == pytest.approx(length * ratio)
    assert per[:, 2] == pytest.approx(C_P * length * np.sum((st.T + 0.01 * st.N) ** 2, axis=1))
    m = ev.evaluate(path[None], np.array([len(path)]))
    assert m.max_tilt[0] == pytest.approx(st.tilt.max())


# -- a straight climb, term by term -------------------------------------------------------
def _slope(cfg, a: float, n: int = 81, res: float = 0.2) -> PathEvaluator:
    xs = np.arange(n) * res
    Xg, _ = np.meshgrid(xs, xs)
    return _evaluator(cfg, 0.5 + a * Xg, res)


def test_straight_climb_hand_worked(flat) -> None:
    """8 m east up a 0.2 rad plane: f4 = 8 / cos 0.2, f1 = f4, f2 = f4 (G_x / 6) / N_front,
    f3 = c_P f4 sum_i (G_x / 6 + C_rr N_i)^2 / v; the tilt is 0.2."""
    p = 0.2
    ev = _slope(flat, math.tan(p))
    path = np.column_stack([np.linspace(3.0, 11.0, 33), np.full(33, 8.0)])
    m = ev.evaluate(path[None], np.array([33]))
    L = 8.0 / math.cos(p)
    gn, gx = W * math.cos(p), W * math.sin(p)
    N = gn / 6 - gx * CG * X
    T = gx / 2 * _shares(N)
    D = T + 0.01 * N
    assert m.F[0, 1:] == pytest.approx(
        [L * T[0] / N[0], C_P * L * float(np.sum(D**2)), L], rel=1e-9
    )
    # the light front wheels drive a little less, their motors droop less: f1 just above f4
    assert L < m.F[0, 0] < 1.01 * L
    assert m.max_tilt[0] == pytest.approx(p)


def test_climb_energy_terms_separately(flat) -> None:
    """The climb's pieces: traction work sum T L = m g h; rolling drive work
    sum C_rr N L = C_rr m g cos(p) L; without rolling resistance f3 = c_P L G_x^2 / 6 / v
    (27.3 J for 8 m at 0.2 rad); on level ground f3 = c_P L (C_rr W)^2 / 6 / v."""
    p = 0.2
    path = np.column_stack([np.linspace(3.0, 11.0, 33), np.full(33, 8.0)])
    L = 8.0 / math.cos(p)
    prof = _slope(flat, math.tan(p)).profile(path)
    rise = 8.0 * math.tan(p)
    assert float(np.sum(prof["T"].sum(axis=1) * prof["L"])) == pytest.approx(W * rise)
    assert float(np.sum(0.01 * prof["N"].sum(axis=1) * prof["L"])) == pytest.approx(
        0.01 * W * math.cos(p) * L
    )
    assert prof["z"] == pytest.approx(0.5 + math.tan(p) * path[:, 0])
    assert prof["tilt"] == pytest.approx(np.full(32, p))
    assert prof["per_segment"][:, 3] == pytest.approx(np.full(32, L / 32))
    dry = rover(FLAT, **{"rover.rolling_resistance": "0"}, **PATH)
    F = _one(_slope(dry, math.tan(p)), path)
    gx = W * math.sin(p)
    N = W * math.cos(p) / 6 - gx * CG * X
    T = gx / 2 * _shares(N)
    assert F[2] == pytest.approx(C_P * L * float(np.sum(T**2)), rel=1e-9)
    assert F[2] == pytest.approx(27.30, abs=0.01)  # 27.29 with equal shares
    fast = rover(FLAT, **{"rover.speed": "2", "rover.max_wheel_speed": "20"}, **PATH)
    level = np.column_stack([np.linspace(3.0, 11.0, 33), np.full(33, 8.0)])
    assert _one(_slope(fast, 0.0), level)[2] == pytest.approx(C_P * 8.0 * (0.01 * W) ** 2 / 12)


def test_f2_floors_the_normal_force_of_an_unloaded_wheel(flat) -> None:
    """A wheel carrying less than 1e-3 m g counts as carrying that: its ratio |T| / floor."""
    ev = _flat(flat)
    N = np.array([[0.01, 100.0, 100.0, 100.0, 100.0, 100.0], [0.0, 100.0, 100, 100, 100, 100]])
    T = np.array([[0.005, 1.0, 1.0, 1.0, 1.0, 1.0], [0.0, -30.0, 1, 1, 1, 1]])
    z = np.zeros((2, 6))
    st = Stance(N=N, T=T, S=z, drive=T, omega=z + 1, rolling=z + 1, pitch=z[:, 0],
                roll=z[:, 0], tilt=z[:, 0], hub_z=z, lifted=z > 0)  # fmt: skip
    out = ev._objectives(st, np.array([2.0, 3.0]))
    floor = 1e-3 * 39.0 * 9.81
    assert out[:, 1] == pytest.approx([2.0 * 0.005 / floor, 3.0 * 0.3])
    assert out[:, 2] == pytest.approx(C_P * np.array([2.0, 3.0]) * np.sum(T**2, axis=1))
    assert out[:, 0] == pytest.approx([2.0, 3.0]) and out[:, 3] == pytest.approx([2.0, 3.0])


# -- symmetry: west and south ---------------------------------------------------------------
def _mirror_x(path: np.ndarray, n: int, res: float) -> np.ndarray:
    return np.column_stack([(n - 1) * res - path[:, 0], path[:, 1]])


def test_west_bound_on_the_mirrored_terrain_scores_as_east_bound(flat) -> None:
    """East path on T, its mirror image (x -> size - x, heading crossing +-pi) on T mirrored
    in x: f1..f4, tilt and gap equal; per segment the curvature flips and the wheels swap
    sides."""
    n, res = 81, 0.2
    z = _rough(21)
    east = _wiggle(22)
    west = _mirror_x(east, n, res)
    a, b = _evaluator(flat, z, res), _evaluator(flat, z[:, ::-1], res)
    ma = a.evaluate(east[None], np.array([len(east)]))
    mb = b.evaluate(west[None], np.array([len(west)]))
    assert ma.F[0, 1] > 0.5 * ma.F[0, 3] and ma.F[0, 0] > 1.001 * ma.F[0, 3]  # it turns, climbs
    got, want = mb.F, ma.F
    assert got == pytest.approx(want, rel=1e-9)
    assert mb.max_tilt == pytest.approx(ma.max_tilt, rel=1e-9)
    sa = a.segments(east[None], np.array([len(east)]), 0.25)
    sb = b.segments(west[None], np.array([len(west)]), 0.25)
    assert sb.kappa == pytest.approx(-sa.kappa, abs=1e-9)
    pa, pb = a.profile(east), b.profile(west)
    assert pb["N"] == pytest.approx(pa["N"][:, SWAP], rel=1e-9, abs=1e-9)
    assert pb["T"] == pytest.approx(pa["T"][:, SWAP], rel=1e-9, abs=1e-9)


def test_west_bound_on_the_terrain_turned_half_round_scores_as_east_bound(flat) -> None:
    """T turned by 180 degrees and the path with it (a rotation, no side swap): every wheel's
    load and traction equal, f1..f4 equal."""
    n, res = 81, 0.2
    z = _rough(31)
    east = _wiggle(32)
    west = (n - 1) * res - east
    a, b = _evaluator(flat, z, res), _evaluator(flat, z[::-1, ::-1], res)
    assert _one(b, west) == pytest.approx(_one(a, east), rel=1e-9)
    pa, pb = a.profile(east), b.profile(west)
    assert pb["N"] == pytest.approx(pa["N"], rel=1e-9, abs=1e-9)
    assert pb["per_segment"] == pytest.approx(pa["per_segment"], rel=1e-9, abs=1e-12)


def test_north_and_south_bound_score_as_east_bound(flat) -> None:
    """The east path transposed (x <-> y) runs north on T transposed; mirrored in y it runs
    south: f1..f4 equal to the east-bound path's."""
    n, res = 81, 0.2
    z = _rough(41)
    east = _wiggle(42)
    north = east[:, ::-1]
    south = np.column_stack([north[:, 0], (n - 1) * res - north[:, 1]])
    F = _one(_evaluator(flat, z, res), east)
    assert _one(_evaluator(flat, z.T.copy(), res), north) == pytest.approx(F, rel=1e-9)
    assert _one(_evaluator(flat, z.T[::-1].copy(), res), south) == pytest.approx(F, rel=1e-9)
    west = _mirror_x(south, n, res)[::-1]  # and back east, driven the other way round
    assert np.all(np.isfinite(_one(_evaluator(flat, z.T[::-1, ::-1].copy(), res), west)))


def test_driving_a_path_backwards_on_a_plane_turns_the_other_way(flat) -> None:
    """A level S-bend driven either way: the same turning, so the same f1, f2, f3, f4."""
    ev = _flat(flat)
    x = np.linspace(2.0, 14.0, 49)
    path = np.column_stack([x, 8.0 + 1.5 * np.sin(0.6 * x)])
    assert _one(ev, path[::-1]) == pytest.approx(_one(ev, path), rel=1e-9)


# -- resample -------------------------------------------------------------------------------
def test_resample_hand_worked() -> None:
    """Segments longer than the spacing are cut evenly, vertices kept, exact multiples not
    cut once more."""
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.25]])
    out = resample(path, 0.3)
    assert out == pytest.approx(
        np.array([[0, 0], [0.25, 0], [0.5, 0], [0.75, 0], [1, 0], [1, 0.25]], float)
    )
    assert len(resample(path, 0.25)) == 6
    assert resample(np.array([[0.0, 0.0], [0.0, -0.1]]), 1.0) == pytest.approx(
        np.array([[0.0, 0.0], [0.0, -0.1]])
    )
