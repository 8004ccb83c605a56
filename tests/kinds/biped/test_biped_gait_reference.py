"""The gait parametrisation against independent references: hand-solved cubics, scipy's clamped
spline, finite differences of positions, hand-worked knot positions and step setups, the
mirror symmetry of consecutive steps; on turning gaits over slopes and stairs (both signs)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.spatial import ConvexHull

from sim.core.scenario import parse_scenario
from sim.kinds.biped import gait
from sim.kinds.biped import spatial as sp

NP = sp.NP
H = 1e-5  # s, finite-difference step of the references (not gait.FD_STEP)


def _config(terrain: str = "", turn: float = 0.0, **gait_update):
    cfg = parse_scenario(f"name: t\nkind: biped\n{terrain}")
    # turning is validated for flat ground only; the gait itself turns anywhere
    return cfg.model_copy(
        update={"gait": cfg.gait.model_copy(update={"turn": turn, **gait_update})}
    )


CASES = {
    "slope_up_turn_left": ("terrain: {type: slope, angle: 0.12}\n", 0.25),
    "slope_down_turn_right": ("terrain: {type: slope, angle: -0.09}\n", -0.2),
    "stairs_up_turn_right": (
        "terrain: {type: stairs, height: 0.05}\ngait: {step_length: 0.2}\n",
        -0.3,
    ),
    "stairs_down_turn_left": (
        "terrain: {type: stairs, height: -0.04}\ngait: {step_length: 0.2}\n",
        0.15,
    ),
    "flat_turn_left": ("", 0.3),
}


@pytest.fixture(scope="module")
def configs():
    return {k: _config(terrain, turn) for k, (terrain, turn) in CASES.items()}


@pytest.fixture
def setups(configs):
    """Built in each test (1 ms each), so each test is seen to run make_setup."""
    return {k: (cfg, gait.make_setup(cfg)) for k, cfg in configs.items()}


def _random_P(setup, cfg, seed: int) -> list[float]:
    xl, xu = gait.bounds(setup, cfg)
    rng = np.random.default_rng(seed)
    return [float(v) for v in xl + (xu - xl) * rng.uniform(0.1, 0.9, len(xl))]


def _rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1.0]])


def _seg_of(setup, P, t: float) -> int:
    k = gait.knots(setup, P[0])
    return int(np.clip(np.searchsorted(np.asarray(k[1:4]), t, side="right"), 0, 3))


def _pel(setup, P, t: float, seg: int | None = None):
    seg = _seg_of(setup, P, t) if seg is None else seg
    return gait.pelvis(NP, setup, P, seg, t)


def _vec(v) -> np.ndarray:
    return np.asarray([float(c) for c in v])


# -- splines ---------------------------------------------------------------------------------
def test_hermite_is_the_hand_solved_cubic() -> None:
    """hermite: value, first and second derivative of the cubic fixed by its end conditions."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        y0, m0, y1, m1 = rng.normal(size=4) * [1, 3, 1, 3]
        h = rng.uniform(0.1, 2.0)
        # a + b t + c t^2 + d t^3 with y(0)=y0, y'(0)=m0, y(h)=y1, y'(h)=m1
        A = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, h, h * h, h**3], [0, 1, 2 * h, 3 * h * h]])
        a, b, c, d = np.linalg.solve(A, [y0, m0, y1, m1])
        for s in rng.uniform(-0.2, 1.2, 4):
            t = s * h
            v, dv, ddv = gait.hermite(y0, m0, y1, m1, h, s)
            assert v == pytest.approx(a + b * t + c * t * t + d * t**3, abs=1e-10)
            assert dv == pytest.approx(b + 2 * c * t + 3 * d * t * t, abs=1e-9)
            assert ddv == pytest.approx(2 * c + 6 * d * t, abs=1e-8)
    # the smoothstep by hand: 3 s^2 - 2 s^3
    assert gait.hermite(0.0, 0.0, 1.0, 0.0, 1.0, 0.25) == pytest.approx((0.15625, 1.125, 3.0))


def test_three_knot_spline_is_scipys_clamped_cubic_spline() -> None:
    """_three_knot: the C2 clamped spline through three equally spaced knots (scipy's)."""
    rng = np.random.default_rng(4)
    for _ in range(4):
        y0, y1, y2, m0, m2 = rng.normal(size=5)
        h = rng.uniform(0.1, 1.0)
        ref = CubicSpline([0.0, h, 2 * h], [y0, y1, y2], bc_type=((1, m0), (1, m2)))
        for t in rng.uniform(0, 2 * h, 6):
            got = gait._three_knot(y0, m0, y1, y2, m2, h, t, t < h)
            want = (ref(t), ref(t, 1), ref(t, 2))
            np.testing.assert_allclose(got, want, atol=1e-9)


# -- the step setup --------------------------------------------------------------------------
def test_knots_segments_and_samples_by_hand(setups) -> None:
    """Knots [0, rT/2, T/2, T - rT/2, T], samples per segment and their midpoints."""
    _, s = setups["flat_turn_left"]
    assert gait.knots(s, 0.2) == pytest.approx((0.0, 0.06, 0.3, 0.54, 0.6))
    assert gait.segment_span(s, 0.4, 2) == pytest.approx((0.3, 0.48))
    assert gait.segment_samples(32) == (5, 11, 11, 5)
    assert gait.segment_samples(8) == (2, 2, 2, 2)
    assert gait.segment_samples(100) == (15, 35, 35, 15)
    np.testing.assert_allclose(gait.segment_points(4), [0.125, 0.375, 0.625, 0.875])


def test_the_step_setup_by_hand(setups) -> None:
    """make_setup: step numbers, stair offsets and peaks, weight, the bounds of P."""
    cfg, s = setups["stairs_up_turn_right"]
    assert (s.L, s.T, s.d, s.rise, s.slope, s.turn) == pytest.approx(
        (0.2, 0.6, 0.08, 0.05, 0, -0.3)
    )
    assert s.stairs and s.tread_offset == pytest.approx(0.03) and s.peak_base == pytest.approx(0.05)
    assert gait.tread_offset(cfg) == pytest.approx(0.5 * (0.12 - 0.06))
    assert s.mu == pytest.approx(0.8) and s.lean == 0.0
    assert s.weight == pytest.approx(cfg.robot.total_mass * 9.81)
    assert s.samples == (5, 11, 11, 5)
    _, down = setups["stairs_down_turn_left"]
    assert down.stairs and down.peak_base == 0.0 and down.rise == pytest.approx(-0.04)
    cfg2, slope = setups["slope_up_turn_left"]
    assert not slope.stairs and slope.tread_offset == 0.0 and slope.peak_base == 0.0
    assert gait.tread_offset(cfg2) == 0.0
    assert slope.rise == pytest.approx(0.16 * math.tan(0.12)) and slope.slope == 0.12
    lean = gait.make_setup(_config(torso_lean=0.1, samples=20))
    assert lean.lean == 0.1 and lean.samples == (3, 7, 7, 3)
    assert gait.make_setup(_config(), samples=100).samples == (15, 35, 35, 15)
    xl, xu = gait.bounds(s, cfg)
    leg, z_lo, z_hi = 0.6, 0.05 + 0.55 * 0.6, 0.05 + s.model.reach
    np.testing.assert_allclose(
        xl, [0.1, -0.2, 0.2, z_lo, z_lo, -0.12, -0.04, -0.32 / 0.6, 0.02], atol=1e-12
    )
    np.testing.assert_allclose(
        xu, [0.6, 0.0, 2.0, z_hi, z_hi, 0.12, 0.12, 0.32 / 0.6, 0.02 + 0.25 * leg], atol=1e-12
    )


@pytest.mark.parametrize("case", list(CASES))
def test_feet_of_the_step_are_where_the_step_says(setups, case) -> None:
    """Lift-off and landing: one step length ahead/behind and 2d aside, rotated by half the
    turn, the stair rise up/down; soles tilted with the slope and turned by -psi/+psi."""
    _, s = setups[case]
    L, d, psi, rise, slope = s.L, s.d, s.turn, s.rise, s.slope
    np.testing.assert_allclose(s.stance.sole, 0.0)
    for pose, sign in ((s.lift_off, -1.0), (s.landing, 1.0)):
        want = _rz(sign * psi / 2) @ [sign * L, -2 * d, 0.0]
        np.testing.assert_allclose(pose.sole, [want[0], want[1], sign * rise], atol=1e-12)
        a = sign * psi
        x_axis = [math.cos(slope) * math.cos(a), math.cos(slope) * math.sin(a), math.sin(slope)]
        normal = [-math.sin(slope) * math.cos(a), -math.sin(slope) * math.sin(a), math.cos(slope)]
        np.testing.assert_allclose(pose.rotation[:, 0], x_axis, atol=1e-12)
        np.testing.assert_allclose(pose.rotation[:, 2], normal, atol=1e-12)
    np.testing.assert_allclose(s.stance.rotation[:, 2], [-math.sin(slope), 0, math.cos(slope)])
    # stance and the next foothold are as far apart as one foothold and the next
    assert np.linalg.norm(s.landing.sole[:2]) == pytest.approx(math.hypot(L, 2 * d))
    assert np.linalg.norm(s.lift_off.sole[:2]) == pytest.approx(math.hypot(L, 2 * d))


def test_the_supports_are_the_hulls_of_the_soles_on_the_ground() -> None:
    """Single support: the stance sole (l x w); double: the hull of both soles, origin midway;
    on stairs the double support is horizontal, on a slope it lies in the slope."""
    s = gait.make_setup(_config())
    ssp, dsp1, dsp2 = s.supports["ssp"], s.supports["dsp1"], s.supports["dsp2"]
    assert ConvexHull(ssp.outline).volume == pytest.approx(0.18 * 0.10)
    box = [(x, y) for x in (-0.06, 0.12) for y in (-0.05, 0.05)]
    rear = [(x - 0.16, y - 0.16) for x, y in box]
    ahead = [(x + 0.16, y - 0.16) for x, y in box]
    assert ConvexHull(dsp1.outline).volume == pytest.approx(ConvexHull(box + rear).volume)
    assert ConvexHull(dsp2.outline).volume == pytest.approx(ConvexHull(box + ahead).volume)
    np.testing.assert_allclose(dsp1.origin, [-0.08, -0.08, 0.0], atol=1e-12)
    np.testing.assert_allclose(dsp2.origin, [0.08, -0.08, 0.0], atol=1e-12)
    np.testing.assert_allclose(ssp.origin, 0.0)
    st = gait.make_setup(
        _config("terrain: {type: stairs, height: 0.05}\ngait: {step_length: 0.2}\n")
    )
    np.testing.assert_allclose(st.supports["dsp2"].rotation, np.eye(3))
    np.testing.assert_allclose(st.supports["dsp2"].origin, [0.1, -0.08, 0.025], atol=1e-12)
    sl = gait.make_setup(_config("terrain: {type: slope, angle: 0.1}\n"))
    np.testing.assert_allclose(sl.supports["dsp1"].rotation, sl.stance.rotation)
    np.testing.assert_allclose(sl.supports["ssp"].rotation, sl.stance.rotation)


def test_terrain_height_by_hand() -> None:
    """Slope: x tan(angle); stairs: treads one step (0.2 m) long centred 3 cm ahead of the
    ankles."""
    st = gait.make_setup(
        _config("terrain: {type: stairs, height: 0.05}\ngait: {step_length: 0.2}\n")
    )
    xs = np.array([-0.2, -0.071, -0.069, 0.0, 0.129, 0.131, 0.32, 0.331])
    np.testing.assert_allclose(
        gait.terrain_height(NP, st, xs), [-0.05, -0.05, 0, 0, 0, 0.05, 0.05, 0.1], atol=1e-12
    )
    sl = gait.make_setup(_config("terrain: {type: slope, angle: -0.2}\n"))
    assert gait.terrain_height(NP, sl, 0.3) == pytest.approx(0.3 * math.tan(-0.2))


def test_stance_share_ramps_by_hand(setups) -> None:
    """1/2 -> 1 over DSP1 (smoothstep), 1 in SSP, 1 -> 1/2 over DSP2; symmetric in time."""
    _, s = setups["flat_turn_left"]
    P = [0.2] * 9  # td1 = 0.06, td2 = 0.54
    assert gait.stance_share(s, P, 0, 0.0) == pytest.approx(0.5)
    assert gait.stance_share(s, P, 0, 0.015) == pytest.approx(0.5 + 0.5 * 0.15625)
    assert gait.stance_share(s, P, 0, 0.06) == pytest.approx(1.0)
    assert gait.stance_share(s, P, 1, 0.2) == 1.0 and gait.stance_share(s, P, 2, 0.4) == 1.0
    assert gait.stance_share(s, P, 3, 0.585) == pytest.approx(0.5 + 0.5 * 0.15625)
    assert gait.stance_share(s, P, 3, 0.6) == pytest.approx(0.5)


# -- the pelvis ------------------------------------------------------------------------------
@pytest.mark.parametrize("case", list(CASES))
def test_pelvis_passes_through_the_knots_p_defines(setups, case) -> None:
    """Hip at t0, tm, tc: (P2, P6 - d, P4 + k P2), (P2 + L/2, P7 - d, P5 + ...), (P2 + L, -P6 - d,
    ...) rotated by the pelvis yaw -psi/2, 0, psi/2; its own-frame speed (P3 L/T, +-P8)."""
    cfg, s = setups[case]
    P = _random_P(s, cfg, 11)
    L, T, d, psi, k = s.L, s.T, s.d, s.turn, s.rise / s.L
    wz = psi / T
    knots = [
        (0.0, 0, -psi / 2, (P[1], P[5] - d, P[3] + k * P[1]), (P[2] * L / T, P[7])),
        (0.5 * T, 1, 0.0, (P[1] + L / 2, P[6] - d, P[4] + k * (P[1] + L / 2)), None),
        (0.5 * T, 2, 0.0, (P[1] + L / 2, P[6] - d, P[4] + k * (P[1] + L / 2)), None),
        (T, 3, psi / 2, (P[1] + L, -P[5] - d, P[3] + k * (P[1] + L)), (P[2] * L / T, -P[7])),
    ]
    for t, seg, yaw, (x, y, z), speed in knots:
        pel = _pel(s, P, t, seg)
        assert float(pel.yaw) == pytest.approx(yaw, abs=1e-12)
        np.testing.assert_allclose(np.asarray(pel.R, float), _rz(yaw), atol=1e-12)
        want = _rz(yaw) @ [x, y, 0.0]
        np.testing.assert_allclose(_vec(pel.p), [want[0], want[1], z], atol=1e-12)
        assert _vec(pel.w) == pytest.approx([0.0, 0.0, wz])
        np.testing.assert_allclose(_vec(pel.alpha), 0.0)
        if speed is not None:  # d/dt Rz(yaw) r = Rz(yaw) (r' + wz e_z x r)
            own = _rz(-yaw) @ _vec(pel.v) - wz * np.array([-y, x, 0.0])
            np.testing.assert_allclose(own, [*speed, k * P[2] * L / T], atol=1e-12)


@pytest.mark.parametrize("case", list(CASES))
def test_pelvis_rates_are_the_derivatives_of_its_pose(setups, case) -> None:
    """v, a and the yaw rate against central differences of p and yaw, all over the step."""
    cfg, s = setups[case]
    P = _random_P(s, cfg, 12)
    ts = np.random.default_rng(5).uniform(0.001, s.T - 0.001, 12)
    for t in ts:
        seg = _seg_of(s, P, t)
        pel, lo, hi = (_pel(s, P, t + dt, seg) for dt in (0.0, -H, H))
        v_fd = (_vec(hi.p) - _vec(lo.p)) / (2 * H)
        a_fd = (_vec(hi.p) - 2 * _vec(pel.p) + _vec(lo.p)) / H**2
        np.testing.assert_allclose(_vec(pel.v), v_fd, atol=1e-7)
        np.testing.assert_allclose((_vec(hi.v) - _vec(lo.v)) / (2 * H), _vec(pel.a), atol=1e-5)
        np.testing.assert_allclose(_vec(pel.a), a_fd, atol=2e-3)
        assert (hi.yaw - lo.yaw) / (2 * H) == pytest.approx(pel.w[2], abs=1e-9)


@pytest.mark.parametrize("case", list(CASES))
def test_pelvis_is_smooth_across_the_mid_knot_and_symmetric_in_time(setups, case) -> None:
    """At tm the two SSP halves agree in p, v and a (a C2 spline); the hip's height over
    the ground line is even about tm and its forward travel odd."""
    cfg, s = setups[case]
    P = _random_P(s, cfg, 13)
    a, b = _pel(s, P, 0.5 * s.T, 1), _pel(s, P, 0.5 * s.T, 2)
    for key in ("p", "v", "a"):
        np.testing.assert_allclose(_vec(getattr(a, key)), _vec(getattr(b, key)), atol=1e-10)
    k = s.rise / s.L
    for t in np.random.default_rng(6).uniform(0, s.T, 5):
        fwd, back = _pel(s, P, t), _pel(s, P, s.T - t)
        # back in the pelvis' own (unrotated) frame
        rf, rb = _rz(-fwd.yaw) @ _vec(fwd.p), _rz(-back.yaw) @ _vec(back.p)
        assert rf[0] + rb[0] == pytest.approx(2 * P[1] + s.L, abs=1e-12)
        assert rf[2] - k * rf[0] == pytest.approx(rb[2] - k * rb[0], abs=1e-12)
        assert fwd.yaw == pytest.approx(-back.yaw, abs=1e-12)


def _next_step_start(s, mirror, P, t=0.0):
    """The next step's pelvis at t (its own frame: the landing foot, mirrored) in this
    step's frame: the next step is this one mirrored, turning the other way."""
    M = np.diag([1.0, -1.0, 1.0])
    nxt = _pel(mirror, P, t)
    yaw0 = s.turn  # the landing foot's yaw
    p = s.landing.sole + _rz(yaw0) @ M @ _vec(nxt.p)
    v = _rz(yaw0) @ M @ _vec(nxt.v)
    return p, v, yaw0 - float(nxt.yaw)


@pytest.mark.parametrize("case", list(CASES))
def test_the_step_ends_where_the_mirrored_next_step_starts(setups, case) -> None:
    """Pelvis position and yaw at tc equal the next step's at t0 (theta_right(t) =
    theta_left(t - tc)); and so do the joint angles, legs swapped."""
    cfg, s = setups[case]
    mirror = gait.make_setup(
        cfg.model_copy(update={"gait": cfg.gait.model_copy(update={"turn": -s.turn})})
    )
    P = _random_P(s, cfg, 14)
    end = _pel(s, P, s.T, 3)
    p, _, yaw = _next_step_start(s, mirror, P)
    np.testing.assert_allclose(_vec(end.p), p, atol=1e-12)
    assert float(end.yaw) == pytest.approx(yaw, abs=1e-12)
    a = gait.evaluate_at(s, np.array(P), np.array([s.T]))
    b = gait.evaluate_at(mirror, np.array(P), np.array([0.0]))
    np.testing.assert_allclose(a["q"][0, 0:6], b["q"][0, 6:12], atol=1e-9)
    np.testing.assert_allclose(a["q"][0, 6:12], b["q"][0, 0:6], atol=1e-9)


@pytest.mark.parametrize(
    "terrain",
    [
        "terrain: {type: slope, angle: 0.12}\n",
        "terrain: {type: stairs, height: -0.04}\ngait: {step_length: 0.2}\n",
        "",
    ],
)
def test_velocity_is_continuous_across_the_step_boundary_walking_straight(terrain) -> None:
    """Straight: the pelvis' velocity and the joint rates at tc are the next step's at t0."""
    cfg = _config(terrain)
    s = gait.make_setup(cfg)
    P = _random_P(s, cfg, 15)
    end = _pel(s, P, s.T, 3)
    _, v, _ = _next_step_start(s, s, P)
    np.testing.assert_allclose(_vec(end.v), v, atol=1e-12)
    ev = gait.evaluate_at(s, np.array(P), np.array([0.0, s.T]))
    np.testing.assert_allclose(ev["qd"][1, 0:6], ev["qd"][0, 6:12], atol=1e-5)
    np.testing.assert_allclose(ev["qd"][1, 6:12], ev["qd"][0, 0:6], atol=1e-5)


@pytest.mark.xfail(
    strict=True,
    reason="known: a turning step rotates the pelvis about the "
    "stance sole, so at the step change its velocity jumps by psi/T x (landing)",
)
def test_velocity_is_continuous_across_the_step_boundary_while_turning(setups) -> None:
    """Turning: the pelvis' velocity at tc is the next step's at t0 (it is not, see xfail)."""
    cfg, s = setups["flat_turn_left"]
    mirror = gait.make_setup(
        cfg.model_copy(update={"gait": cfg.gait.model_copy(update={"turn": -s.turn})})
    )
    P = _random_P(s, cfg, 15)
    _, v, _ = _next_step_start(s, mirror, P)
    np.testing.assert_allclose(_vec(_pel(s, P, s.T, 3).v), v, atol=1e-6)


# -- the swing foot --------------------------------------------------------------------------
def _foot(s, P, t, seg=None):
    seg = _seg_of(s, P, t) if seg is None else seg
    sole, rot = gait.swing_foot(NP, s, P, seg, t)
    return _vec(sole), np.asarray(rot, float)


@pytest.mark.parametrize("case", list(CASES))
def test_swing_foot_leaves_and_lands_where_the_step_says_and_peaks_midway(setups, case) -> None:
    """The sole at td1 is the lift-off pose, at td2 the landing pose (in DSP they stay put);
    at tm it is beside the stance foot, P9 above the higher tread, facing ahead."""
    cfg, s = setups[case]
    P = _random_P(s, cfg, 16)
    _, td1, tm, td2, _ = gait.knots(s, P[0])
    for t, seg, pose in ((td1, 1, s.lift_off), (0.3 * td1, 0, s.lift_off), (td2, 2, s.landing)):
        sole, rot = _foot(s, P, t, seg)
        np.testing.assert_allclose(sole, pose.sole, atol=1e-12)
        np.testing.assert_allclose(rot, pose.rotation, atol=1e-12)
    sole, rot = _foot(s, P, s.T, 3)
    np.testing.assert_allclose(sole, s.landing.sole, atol=1e-12)
    np.testing.assert_allclose(rot, s.landing.rotation, atol=1e-12)
    for seg in (1, 2):
        sole, rot = _foot(s, P, tm, seg)
        peak = max(0.0, s.rise) if s.stairs else 0.0
        np.testing.assert_allclose(sole, [0.0, -2 * s.d, peak + P[8]], atol=1e-12)
        slope = s.slope
        np.testing.assert_allclose(rot[:, 0], [math.cos(slope), 0, math.sin(slope)], atol=1e-12)


@pytest.mark.parametrize("case", list(CASES))
def test_swing_foot_moves_along_its_hand_worked_profile(setups, case) -> None:
    """Forward travel and yaw follow smoothstep (cubic) or, on stairs, the quintic
    10 s^3 - 15 s^4 + 6 s^5, positions rotating with half the foot's yaw; height: scipy's
    clamped spline through (-rise, peak, rise)."""
    cfg, s = setups[case]
    P = _random_P(s, cfg, 17)
    _, td1, tm, td2, _ = gait.knots(s, P[0])
    peak = (max(0.0, s.rise) if s.stairs else 0.0) + P[8]
    zref = CubicSpline([td1, tm, td2], [-s.rise, peak, s.rise], bc_type=((1, 0.0), (1, 0.0)))
    for sig in (0.1, 0.25, 0.6, 0.9):
        smooth = sig**3 * (10 - 15 * sig + 6 * sig**2) if s.stairs else 3 * sig**2 - 2 * sig**3
        t = td1 + sig * (td2 - td1)
        sole, rot = _foot(s, P, t)
        yaw = -s.turn + 2 * s.turn * smooth
        own = _rz(-yaw / 2) @ [sole[0], sole[1], 0.0]
        np.testing.assert_allclose(own[:2], [-s.L + 2 * s.L * smooth, -2 * s.d], atol=1e-12)
        assert sole[2] == pytest.approx(float(zref(t)), abs=1e-12)
        c = math.cos(s.slope)
        np.testing.assert_allclose(
            rot[:, 0], [c * math.cos(yaw), c * math.sin(yaw), math.sin(s.slope)], atol=1e-12
        )


@pytest.mark.parametrize("case", list(CASES))
def test_swing_foot_is_at_rest_at_lift_off_and_touch_down_and_smooth_midway(setups, case) -> None:
    """Finite differences: zero speed at td1 and td2, equal speed on both sides of tm; on
    stairs also zero acceleration of the forward travel at lift-off."""
    cfg, s = setups[case]
    P = _random_P(s, cfg, 18)
    _, td1, tm, td2, _ = gait.knots(s, P[0])
    h = 1e-6
    for t, seg, dt in ((td1, 1, h), (td2, 2, -h)):
        moved = (_foot(s, P, t + dt, seg)[0] - _foot(s, P, t, seg)[0]) / abs(dt)
        np.testing.assert_allclose(moved, 0.0, atol=1e-4)
    left = (_foot(s, P, tm, 1)[0] - _foot(s, P, tm - h, 1)[0]) / h
    right = (_foot(s, P, tm + h, 2)[0] - _foot(s, P, tm, 2)[0]) / h
    np.testing.assert_allclose(left, right, atol=1e-4)
    assert np.linalg.norm(left[:2]) > 0.1  # it moves: mid-swing at speed
    if s.stairs:
        h = 1e-3
        x = [
            float(np.linalg.norm(_foot(s, P, td1 + k * h, 1)[0][:2] - s.lift_off.sole[:2]))
            for k in (0, 1, 2)
        ]
        assert x[1] < 2e-5 and x[2] < 1e-4  # cubic start: ~ (sig)^3


# -- the whole step --------------------------------------------------------------------------
@pytest.mark.parametrize("case", ["slope_up_turn_left", "stairs_down_turn_left"])
def test_joint_rates_are_the_derivatives_of_the_joint_angles(setups, case) -> None:
    """qd at any instant against central differences (2 ms) of q at the instants around it."""
    cfg, s = setups[case]
    P = np.array(_random_P(s, cfg, 19))
    h = 2e-3
    ts = np.array([0.03, 0.17, 0.31, 0.45, 0.57])
    ts = ts[np.all([np.abs(ts - k) > 2 * h for k in gait.knots(s, P[0])], axis=0)]
    mid = gait.evaluate_at(s, P, ts)
    lo, hi = gait.evaluate_at(s, P, ts - h), gait.evaluate_at(s, P, ts + h)
    np.testing.assert_allclose(mid["qd"], (hi["q"] - lo["q"]) / (2 * h), atol=2e-3)
    np.testing.assert_allclose(
        mid["pelvis"], [np.asarray(_pel(s, list(P), t).p, float) for t in ts]
    )
    np.testing.assert_allclose(mid["pelvis_yaw"], -0.5 * s.turn + s.turn * ts / s.T, atol=1e-12)
    assert np.all(mid["q"][:, 12] == 0.0) and np.all(mid["q"][:, 13] == 0.0)


def test_evaluate_samples_the_step_in_time_order_with_midpoint_weights(setups) -> None:
    """evaluate: midpoint samples of the four segments, weights summing to T, the phase of
    each sample, the swing foot's lowest corner P9 above flat ground at tm."""
    cfg = _config(turn=0.0)
    s = gait.make_setup(cfg)
    X = np.array([_random_P(s, cfg, k) for k in (20, 21)])
    ev = gait.evaluate(s, X, (3, 4, 4, 3))
    r = X[:, :1]
    assert ev.t.shape == (2, 14) and ev.q.shape == (2, 14, 14) and ev.gap.shape == (2, 8)
    np.testing.assert_allclose(ev.t[:, 0:1], (0.5 / 3) * 0.5 * r * s.T)
    np.testing.assert_allclose(ev.t[:, 13:14], s.T - (0.5 / 3) * 0.5 * r * s.T)
    assert np.all(np.diff(ev.t, axis=1) > 0)
    np.testing.assert_allclose(ev.w.sum(axis=1), s.T)
    np.testing.assert_allclose(ev.w[:, :3], np.broadcast_to(0.5 * r * s.T / 3, (2, 3)))
    assert ev.phase.tolist() == [0] * 3 + [1] * 8 + [2] * 3
    assert ev.work() == pytest.approx(np.sum(ev.w * np.abs(ev.tau * ev.qd).sum(axis=2), axis=1))
    assert ev.power.shape == ev.tau.shape
    assert np.all(ev.stance_share[:, 3:11] == 1.0) and np.all(ev.stance_share[:, :3] < 1.0)
    for key in ("zmp", "zmp_world", "margin", "fn", "ft", "reach", "com", "pelvis", "pelvis_yaw"):
        assert np.all(np.isfinite(getattr(ev, key))), key
    assert ev.reach.shape == (2, 14, 2) and ev.com.shape == (2, 14, 3)
    # at tm (the swing foot flat, turned ahead) every corner is P9 above the flat ground
    P = [np.float64(v) for v in X[0]]
    top = gait.sample(NP, s, P, 1, np.float64(1.0))
    np.testing.assert_allclose(top["gaps"], X[0, 8], atol=1e-12)
    assert float(top["gap"]) == pytest.approx(X[0, 8])
    low = gait.sample(NP, s, P, 2, np.float64(0.5))
    assert float(low["gap"]) == pytest.approx(min(low["gaps"])) and float(low["gap"]) < X[0, 8]
    assert gait.evaluate(s, X[0]).t.shape == (1, sum(s.samples))


def test_stair_gaps_look_past_the_tread_edge() -> None:
    """On stairs each corner also counts the tread 2 cm ahead (toes) or behind (heels)."""
    cfg = _config("terrain: {type: stairs, height: 0.05}\ngait: {step_length: 0.2}\n")
    s = gait.make_setup(cfg)
    P = [np.float64(v) for v in _random_P(s, cfg, 22)]
    out = gait.sample(NP, s, P, 1, np.float64(0.3))
    assert len(out["gaps"]) == 8
    sole, rot = gait.swing_foot(NP, s, P, 1, out["t"])
    ankle = gait.ankle_of(s, sole, rot)
    for k, corner in enumerate(s.model.sole_corners()):
        pt = np.asarray(ankle, float) + np.asarray(rot, float) @ corner
        ahead = gait.EDGE_MARGIN if corner[0] > 0 else -gait.EDGE_MARGIN
        assert out["gaps"][2 * k] == pytest.approx(pt[2] - gait.terrain_height(NP, s, pt[0]))
        want = pt[2] - gait.terrain_height(NP, s, pt[0] + ahead)
        assert out["gaps"][2 * k + 1] == pytest.approx(want)


@pytest.mark.parametrize("case", ["slope_up_turn_left", "stairs_up_turn_right", "flat_turn_left"])
def test_ground_force_is_the_mass_times_the_centre_of_mass_acceleration(setups, case) -> None:
    """Newton for the whole robot: the normal and tangential ground force (RNEA) equal
    M (a_com + g) resolved on the stance sole's plane, a_com from differences of the COM."""
    cfg, s = setups[case]
    P = np.array(_random_P(s, cfg, 23))
    h = 1e-3
    ts = np.array([0.02, 0.13, 0.29, 0.33, 0.47, 0.585])
    ts = ts[np.all([np.abs(ts - k) > 2 * h for k in gait.knots(s, P[0])], axis=0)]
    mid, lo, hi = (gait.evaluate_at(s, P, ts + dt) for dt in (0.0, -h, h))
    F = s.model.mass * ((hi["com"] - 2 * mid["com"] + lo["com"]) / h**2 + [0, 0, 9.81])
    n = s.stance.rotation[:, 2]
    Pl = [np.float64(v) for v in P]
    for t, f in zip(ts, F, strict=True):
        seg = _seg_of(s, Pl, t)
        ta, tb = gait.segment_span(s, P[0], seg)
        out = gait.sample(NP, s, Pl, seg, np.float64((t - ta) / (tb - ta)))
        assert float(out["fn"]) == pytest.approx(f @ n, abs=0.05)
        assert float(out["ft"]) == pytest.approx(np.linalg.norm(f - (f @ n) * n), abs=0.05)
        assert float(out["t"]) == pytest.approx(t)


@pytest.mark.parametrize("case", ["slope_down_turn_right", "stairs_down_turn_left"])
def test_the_joint_angles_put_the_feet_where_the_gait_says(setups, case) -> None:
    """Forward kinematics of the IK's angles: the stance ankle ankle_height along the slope's
    normal above the origin, the swing ankle above its sole; reach = hip-ankle distance."""
    from sim.kinds.biped import dynamics as dy

    cfg, s = setups[case]
    P = _random_P(s, cfg, 24)
    m = s.model
    up = np.array([-math.sin(s.slope), 0.0, math.cos(s.slope)])
    for t in (0.01, 0.2, 0.3, 0.41, 0.59):
        seg = _seg_of(s, P, t)
        q, reach = gait.joint_angles(NP, s, P, seg, t)
        pel = _pel(s, P, t)
        kin = dy.forward_kinematics(NP, m, pel.p, pel.R, q)
        np.testing.assert_allclose(_vec(kin.p[6]), m.ankle_height * up, atol=1e-9)
        sole, rot = _foot(s, P, t)
        np.testing.assert_allclose(_vec(kin.p[12]), sole + m.ankle_height * rot[:, 2], atol=1e-9)
        hip_l = _vec(pel.p) + _rz(float(pel.yaw)) @ np.asarray(m.links[1].offset, float)
        hip_r = _vec(pel.p) + _rz(float(pel.yaw)) @ np.asarray(m.links[7].offset, float)
        assert float(reach[0]) == pytest.approx(np.linalg.norm(hip_l - _vec(kin.p[6])))
        assert float(reach[1]) == pytest.approx(np.linalg.norm(hip_r - _vec(kin.p[12])))
        assert q[12] == s.lean and q[13] == 0.0


def test_the_torso_lean_is_the_waist_pitch() -> None:
    """gait.torso_lean is the waist pitch angle all through the step."""
    cfg = _config(torso_lean=0.12)
    s = gait.make_setup(cfg)
    ev = gait.evaluate_at(s, np.array(_random_P(s, cfg, 25)), np.array([0.0, 0.2, 0.5]))
    np.testing.assert_allclose(ev["q"][:, 12], 0.12)
    np.testing.assert_allclose(ev["q"][:, 13], 0.0)


def _energy(s, P, seg: int, t: float, h: float = 1e-5) -> float:
    """Kinetic + potential energy of the robot at t, link by link from forward kinematics
    (link velocities by central differences of their COM positions and rotations)."""
    from sim.kinds.biped import dynamics as dy

    m = s.model

    def frames(tt):
        q, _ = gait.joint_angles(NP, s, P, seg, tt)
        pel = gait.pelvis(NP, s, P, seg, tt)
        kin = dy.forward_kinematics(NP, m, pel.p, pel.R, q)
        R = [np.asarray(r, float) for r in kin.R]
        c = [
            _vec(p) + Ri @ np.asarray(link.com, float)
            for p, Ri, link in zip(kin.p, R, m.links, strict=True)
        ]
        return R, c

    (R0, c0), (Rm, cm), (Rp, cp) = frames(t), frames(t - h), frames(t + h)
    energy = 0.0
    for k, link in enumerate(m.links):
        v = (cp[k] - cm[k]) / (2 * h)
        W = (Rp[k] - Rm[k]) / (2 * h) @ R0[k].T  # skew(omega)
        w_body = R0[k].T @ np.array([W[2, 1], W[0, 2], W[1, 0]])
        energy += 0.5 * link.mass * v @ v + 0.5 * np.dot(link.inertia, w_body**2)
        energy += link.mass * 9.81 * c0[k][2]
    return energy


@pytest.mark.parametrize("case", ["slope_up_turn_left", "stairs_down_turn_left"])
def test_joint_power_is_the_rate_of_the_robots_energy(setups, case) -> None:
    """The ground does no work on feet at rest, so sum tau qd = d/dt (kinetic + potential
    energy) in every phase: the contact correction of the torques and its split between the
    feet in double support add up to the ground's whole reaction."""
    cfg, s = setups[case]
    P = [np.float64(v) for v in _random_P(s, cfg, 26)]
    h = 1e-3
    k = gait.knots(s, P[0])
    for seg, u in ((0, 0.35), (0, 0.7), (1, 0.4), (2, 0.6), (3, 0.3), (3, 0.8)):
        ta, tb = k[seg], k[seg + 1]
        out = gait.sample(NP, s, P, seg, np.float64(u))
        t = float(out["t"])
        power = float(np.dot(np.asarray(out["tau"], float), np.asarray(out["qd"], float)))
        rate = (_energy(s, P, seg, t + h) - _energy(s, P, seg, t - h)) / (2 * h)
        assert ta < t - h and t + h < tb
        assert power == pytest.approx(rate, abs=0.02 + 1e-3 * abs(rate)), (seg, u)


def test_a_population_is_laid_out_row_by_row() -> None:
    """evaluate(X)'s rows are the rows' own steps (the SSP gaps too, finite, each the least
    corner gap of its sample); a degenerate row (no double support) warns of nothing."""
    import warnings

    cfg = _config(turn=0.0)
    s = gait.make_setup(cfg)
    X = np.array([_random_P(s, cfg, k) for k in (30, 31, 32)])
    ev = gait.evaluate(s, X, (3, 4, 4, 3))
    assert ev.gap.shape == (3, 8) and np.all(np.isfinite(ev.gap))
    for i in range(3):
        one = gait.evaluate(s, X[i], (3, 4, 4, 3))
        np.testing.assert_allclose(one.gap[0], ev.gap[i])
        np.testing.assert_allclose(one.q[0], ev.q[i])
        P = [np.float64(v) for v in X[i]]
        mid = gait.sample(NP, s, P, 2, np.float64(gait.segment_points(4)[1]))
        assert ev.gap[i, 5] == pytest.approx(float(mid["gap"]))
    flat = X[:1].copy()
    flat[0, 0] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gait.evaluate(s, flat, (3, 4, 4, 3))
        gait.evaluate_at(s, flat[0], np.array([0.0, 0.3]))


def test_evaluate_at_clamps_times_and_starts_each_phase_at_its_knot() -> None:
    """Times outside [0, T] are the step's ends; a knot time belongs to the phase it starts
    (td1: single support, td2: the second double support)."""
    cfg = _config("terrain: {type: slope, angle: 0.08}\n")
    s = gait.make_setup(cfg)
    x = np.array(_random_P(s, cfg, 33))
    out = gait.evaluate_at(s, x, np.array([-0.2, s.T + 0.3]))
    ends = gait.evaluate_at(s, x, np.array([0.0, s.T]))
    for key in ("q", "qd", "tau", "pelvis", "stance_share"):
        np.testing.assert_allclose(out[key], ends[key], err_msg=key)
    _, td1, _, td2, _ = gait.knots(s, x[0])
    at = gait.evaluate_at(s, x, np.array([td1, td2]))
    P = [np.float64(v) for v in x]
    for row, seg in ((0, 1), (1, 3)):
        ref = gait.sample(NP, s, P, seg, np.float64(0.0))
        np.testing.assert_allclose(at["tau"][row], np.asarray(ref["tau"], float), atol=1e-9)
