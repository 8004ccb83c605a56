"""The lecture's four objectives of a path, and the measurements its constraints need, for
many paths at once (padded arrays, the GA's rollouts) or one (a refined polyline).

With `rover.yaw_model: follower` (the default) a path is first driven by a kinematic
rollout of the built-in follower (`follower.rollout`): the segments are its steps, the
stance at each midpoint heading as the rover, turning at its yaw rate, at its speed and
acceleration, each step weighted by its 3D length and its time. With `path` the path is cut
into its own segments l (3D length L_l); the stance is taken at each segment's midpoint,
heading along it, turning at the path's curvature there (the heading's change over
`rover.turn_length`, see `PathEvaluator.segments`), at cruise speed:

- f1 = sum L_l max(rho_l, 1/rho_l): wheel-speed ratios (see `quasistatic.wheel_ratio`), m;
- f2 = sum L_l max_i |T_i| / N_i: the traction a wheel needs per unit load (terrain failure,
  slip), m;
- f3 = sum (M_R g_m^2 r^2 / K_t^2) sum_i D_i^2 * dt_l: the lecture's power (with the
  drive force D_i = motor torque / r = T_i + C_rr N_i), times the time the segment takes
  (L_l / v at cruise speed v with `path`), so the copper-loss energy in J (a sum of powers
  alone would depend on how finely the path is cut);
- f4 = sum L_l, m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kinds.rover.config import OBJECTIVE_NAMES, RoverConfig
from sim.kinds.rover.follower import rollout
from sim.kinds.rover.quasistatic import QuasiStatic, RoverStatics, Stance, wheel_ratio
from sim.kinds.rover.terrain import Terrain

UNITS = {"f1": "m", "f2": "m", "f3": "J", "f4": "m"}
#: normal force (share of the rover's weight) below which a wheel counts as unloaded in f2
UNLOADED = 1e-3


@dataclass(frozen=True)
class PathMetrics:
    """Per path: objectives F (P, 4) in the order f1..f4, and what the constraints read."""

    F: np.ndarray
    max_tilt: np.ndarray  # rad, of the chassis along the path
    min_gap: np.ndarray  # m, between the rover's reach and the nearest rock
    length_xy: np.ndarray  # m, in the plane

    def objective(self, name: str) -> np.ndarray:
        return self.F[:, OBJECTIVE_NAMES.index(name)]


@dataclass(frozen=True)
class Segments:
    """Segment midpoints, headings, curvature, 3D lengths (P, S-1) of padded paths."""

    mid: np.ndarray
    e: np.ndarray
    kappa: np.ndarray
    L: np.ndarray
    valid: np.ndarray


class PathEvaluator:
    """Objectives and constraint measurements of paths on one terrain, for one rover."""

    def __init__(self, terrain: Terrain, config: RoverConfig):
        self.terrain = terrain
        self.statics = RoverStatics.from_config(config)
        self.model = QuasiStatic(terrain, self.statics)
        self.height = terrain.sampler("heights")
        self.clear = terrain.sampler("clearance")
        self.reach = config.rover.footprint_radius
        self.turn_length = config.rover.turn_length
        self.piece = config.planner.step
        self.config = config
        self.follow = config.rover.yaw_model == "follower"

    def segments(self, paths: np.ndarray, n_points: np.ndarray, piece: float) -> Segments:
        """Segments of padded paths cut in pieces about `piece` m long. The curvature of
        segment l is the heading's change from segment l - h to l + h over the arc between
        their midpoints, h = turn_length / (2 piece) (clamped to the path): a corner costs the
        same turn however finely the path is cut."""
        P, S, _ = paths.shape
        paths, n_points = _without_repeats(paths, n_points)
        d = np.diff(paths, axis=1)
        lxy = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
        valid = (np.arange(S - 1)[None] < (n_points - 1)[:, None]) & (lxy > 1e-9)
        z = self.height(paths)[..., 0]
        L = np.where(valid, np.sqrt(lxy**2 + np.diff(z, axis=1) ** 2), 0.0)
        e = np.where(valid[..., None], d / np.where(valid, lxy, 1.0)[..., None], [1.0, 0.0])
        psi = np.arctan2(e[..., 1], e[..., 0])
        both = valid[:, 1:] & valid[:, :-1]
        dpsi = np.where(both, np.angle(np.exp(1j * np.diff(psi, axis=1))), 0.0)
        turned = np.concatenate([np.zeros((P, 1)), np.cumsum(dpsi, axis=1)], axis=1)
        arc = np.cumsum(np.where(valid, lxy, 0.0), axis=1) - 0.5 * lxy
        h = max(1, round(self.turn_length / (2.0 * piece)))
        last = np.maximum(valid.sum(axis=1) - 1, 0)[:, None]
        idx = np.arange(S - 1)[None]
        hi = np.minimum(idx + h, last)
        lo = np.clip(idx - h, 0, last)
        span = np.take_along_axis(arc, hi, 1) - np.take_along_axis(arc, lo, 1)
        dturn = np.take_along_axis(turned, hi, 1) - np.take_along_axis(turned, lo, 1)
        kappa = np.where(span > 1e-9, dturn / np.where(span > 1e-9, span, 1.0), 0.0)
        mid = paths[:, :-1] + 0.5 * d
        return Segments(mid=mid, e=e, kappa=kappa, L=L, valid=valid)

    def evaluate(
        self, paths: np.ndarray, n_points: np.ndarray, piece: float | None = None
    ) -> PathMetrics:
        """Metrics of padded paths (P, S, 2) whose first n_points[p] points are valid, cut in
        pieces about `piece` m long (default the planner's step)."""
        P, S, _ = paths.shape
        if S < 2:
            paths = np.concatenate([paths, paths], axis=1)
            S = 2
        if self.follow:
            ro = rollout(paths, n_points, self.config)
            z = self.height(ro.xy)[..., 0]
            pos = np.concatenate([ro.xy, z[..., None]], axis=-1)
            per, st, rows = self._track(pos, ro.yaw, np.full(ro.moving.shape, ro.dt), ro.moving)
            F = per.sum(axis=1)
            tilt = np.zeros(ro.moving.size)
            tilt[rows] = st.tilt
            tilt = tilt.reshape(ro.moving.shape).max(axis=1)
        else:
            seg = self.segments(paths, n_points, piece or self.piece)
            st = self.model.stance(
                seg.mid.reshape(-1, 2), seg.e.reshape(-1, 2), seg.kappa.reshape(-1)
            )
            F = self._objectives(st, seg.L.reshape(-1)).reshape(P, S - 1, 4).sum(axis=1)
            tilt = np.where(seg.valid, st.tilt.reshape(P, S - 1), 0.0).max(axis=1)
        pts_valid = np.arange(S)[None] < n_points[:, None]
        gap = np.where(pts_valid, self.clear(paths)[..., 0] - self.reach, np.inf).min(axis=1)
        lxy = np.linalg.norm(np.diff(paths, axis=1), axis=-1)
        # over the points as given (seg holds the path without its repeats)
        length = np.where(pts_valid[:, 1:], lxy, 0.0).sum(axis=1)
        return PathMetrics(F=F, max_tilt=tilt, min_gap=gap, length_xy=length)

    def _objectives(self, st: Stance, L: np.ndarray, time: np.ndarray | None = None) -> np.ndarray:
        """Per-segment contributions (M, 4) to f1..f4; `time` (M,) s each segment takes
        (default L / cruise speed)."""
        s = self.statics
        f1 = L * wheel_ratio(st.omega)
        floor = UNLOADED * s.mass * 9.81
        f2 = L * np.max(np.abs(st.T) / np.maximum(st.N, floor), axis=1)
        dt = L / s.speed if time is None else time
        f3 = s.power_coeff * st.power * dt
        return np.column_stack([f1, f2, f3, L])

    def evaluate_poses(
        self, pos: np.ndarray, yaw: np.ndarray, t: np.ndarray
    ) -> tuple[dict[str, float], dict[str, float]]:
        """f1..f4 and f3's parts {terrain, turning} (J) of a driven track: chassis positions
        (K, 3), headings (K,) rad and times (K,) s of its control steps. Each step is a
        segment: the stance at its midpoint, heading as the chassis, turning at the measured
        yaw rate and forward speed, weighted by its 3D length (f1, f2, f4) and its time (f3),
        as the drive's own objectives are."""
        if len(pos) < 2:
            zero = {n: 0.0 for n in OBJECTIVE_NAMES}
            return zero, {"terrain": 0.0, "turning": 0.0}
        dt = np.maximum(np.diff(t), 1e-9)[None]
        per, st, _ = self._track(pos[None], yaw[None], dt, np.ones(dt.shape, bool))
        F = dict(zip(OBJECTIVE_NAMES, per[0].sum(axis=0).tolist(), strict=True))
        turning = float(self.statics.power_coeff * np.sum(st.power_turning * dt[0]))
        return F, {"terrain": F["f3"] - turning, "turning": turning}

    def _track(
        self, pos: np.ndarray, yaw: np.ndarray, dt: np.ndarray, moving: np.ndarray
    ) -> tuple[np.ndarray, Stance, np.ndarray]:
        """Per-step contributions (P, K, 4) of tracks: positions (P, K + 1, 3), headings
        (P, K + 1), step times (P, K), steps driven (P, K); the stances of the steps driven
        and their flat indices (into P K)."""
        P, K = dt.shape
        d = np.diff(pos, axis=1)
        psi = np.unwrap(yaw, axis=1)
        mid_psi = 0.5 * (psi[:, 1:] + psi[:, :-1])
        e = np.stack([np.cos(mid_psi), np.sin(mid_psi)], axis=-1)
        v = np.einsum("pkj,pkj->pk", d[..., :2], e) / dt
        rate = np.diff(psi, axis=1) / dt
        ok = moving & (np.abs(v) > 1e-3)
        kappa = np.where(ok, rate / np.where(ok, v, 1.0), 0.0)
        tm = np.cumsum(dt, axis=1) - 0.5 * dt
        accel = np.gradient(v, axis=1) / np.gradient(tm, axis=1) if K > 1 else np.zeros_like(v)
        mid = pos[:, :-1, :2] + 0.5 * d[..., :2]
        rows = np.nonzero(moving.reshape(-1))[0]  # stances only where the rover drives
        st = self.model.stance(
            mid.reshape(-1, 2)[rows],
            e.reshape(-1, 2)[rows],
            kappa.reshape(-1)[rows],
            np.where(ok, v, 0.0).reshape(-1)[rows],
            np.where(ok, accel, 0.0).reshape(-1)[rows],
        )
        L = np.linalg.norm(d, axis=-1).reshape(-1)[rows]
        per = np.zeros((P * K, 4))
        per[rows] = self._objectives(st, L, dt.reshape(-1)[rows])
        per = per.reshape(P, K, 4)
        per[..., 0] = np.where(ok, per[..., 0], 0.0)  # a ratio at standstill says nothing
        return per, st, rows

    def profile(self, path: np.ndarray, piece: float | None = None) -> dict[str, np.ndarray]:
        """Per-segment details of one path (k, 2): its own segments, or the rollout's steps
        driven with `yaw_model: follower`."""
        paths = path[None]
        n = np.array([len(path)])
        if self.follow:
            ro = rollout(paths, n, self.config)
            z = self.height(ro.xy)[..., 0]
            pos = np.concatenate([ro.xy, z[..., None]], axis=-1)
            per, st, rows = self._track(pos, ro.yaw, np.full(ro.moving.shape, ro.dt), ro.moving)
            return {
                "z": self.height(path)[:, 0],
                "L": per[0, rows, 3],
                "N": st.N,
                "T": st.T,
                "tilt": st.tilt,
                "per_segment": per[0, rows],
            }
        seg = self.segments(paths, n, piece or self.piece)
        v = seg.valid[0]
        st = self.model.stance(seg.mid[0][v], seg.e[0][v], seg.kappa[0][v])
        return {
            "z": self.height(path)[:, 0],
            "L": seg.L[0][v],
            "N": st.N,
            "T": st.T,
            "tilt": st.tilt,
            "per_segment": self._objectives(st, seg.L[0][v]),
        }


def _without_repeats(paths: np.ndarray, n_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Padded paths with each point that repeats the one before it moved behind the valid
    ones: a zero-length segment would otherwise hide a turn across it from the curvature."""
    lxy = np.linalg.norm(np.diff(paths, axis=1), axis=-1)
    S = paths.shape[1]
    keep = np.arange(S)[None] < n_points[:, None]
    keep[:, 1:] &= lxy > 1e-9
    order = np.argsort(~keep, axis=1, kind="stable")
    return np.take_along_axis(paths, order[..., None], 1), keep.sum(axis=1)


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline (k, 2) with extra points so that no segment is longer than `spacing`;
    its own vertices are kept (so the resampled path is the same curve)."""
    d = np.diff(path, axis=0)
    L = np.linalg.norm(d, axis=1)
    n = np.maximum(1, np.ceil(L / spacing - 1e-9).astype(int))
    t = np.concatenate([np.arange(k) / k for k in n])
    seg = np.repeat(np.arange(len(d)), n)
    out = path[seg] + t[:, None] * d[seg]
    return np.vstack([out, path[-1:]])
