"""The fast quasi-static model of the 6-wheel rover standing on the terrain, vectorised over
any number of poses: what the GA's objectives are computed from.

The rover is the Exudyn model's (see `exudyn_model`): a rigid chassis on six sprung vertical
legs, a spherical wheel on each, skid-steered. At a pose (x, y, heading) it stands still,
moving at the cruise speed v and turning at yaw rate kappa v:

1. Wheel hubs sit one radius off the ground along its normal: z_i = h_i + r sqrt(1 + |grad h_i|^2)
   (h_i, grad h_i the surface at the wheel).
2. The chassis plane is the least-squares plane through the hubs in the body frame,
   z = c0 + c1 x + c2 y; its tilt gives pitch atan(c1) and roll atan(c2).
3. Gravity splits into the load normal to that plane, G_n = m g / sqrt(1 + c1^2 + c2^2), and
   the pulls along it, G_x = m g c1 / sqrt(1 + c1^2) (uphill) and G_y = m g c2 / sqrt(1 + c1^2 +
   c2^2), acting at the centre of mass, `cg` above the ground the wheels stand on.
4. Normal forces: equal leg springs k make N_i = a0 + a1 x_i + a2 y_i + k e_i, e_i the hub's
   height above the fitted plane; (a0, a1, a2) balance the load and its moments,
   sum N = G_n, sum N x = -G_x cg, sum N y = -G_y cg. A wheel whose N_i comes out negative
   lifts off, and the balance is solved again without it.
5. Traction (the ground's force along the heading): climbing needs T_sum = G_x, and the
   wheels on the ground share it equally: a motor's torque-speed line (slope
   max_wheel_torque / max_wheel_speed) is far softer than the tyre's friction against slip
   (mu N r^2 / zone), so wheels on the same command deliver the same torque whatever their
   load (which is also what the Exudyn model does). Rolling resistance C_rr N_i is a moment
   at the axle (the load acts a little ahead of the contact), so the motor drives
   T_i + C_rr N_i: that is what the power (f3) sees, while T_i / N_i (f2) is what the ground
   must hold. Turning, the wheels scrub sideways at kappa v x_i against friction mu N_i
   (regularised over the slip `zone`, as in Exudyn), a yaw moment
   M = mu sum N_i x_i sat(kappa v x_i / zone) that the sides supply as opposite tractions
   -b y_i (b = M / sum y_i^2 over the wheels on the ground), recentred so that they add up
   to T_sum again. No wheel gives more than mu N_i: what a nearly unloaded wheel cannot
   hold goes to the others (it would slip, as in Exudyn).
6. Wheel speeds (rolling, in units of v / r): (1 - kappa y_i) sqrt(1 + s_i^2), s_i the
   surface's slope at the wheel along the heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.terrain import Terrain

G = 9.81
#: mass of a leg link (between the spring and the wheel), share of a wheel's mass
LEG_MASS_SHARE = 0.5


@dataclass(frozen=True)
class RoverStatics:
    """The constants of the model, from the scenario."""

    wheel_xy: np.ndarray  # (6, 2) body frame
    radius: float
    mass: float  # kg, whole rover
    cg: float  # m, centre of mass above the ground under the wheels
    k: float  # N/m, leg spring in series with the contact
    mu: float
    crr: float
    zone: float  # m/s
    speed: float  # m/s
    power_coeff: float  # M_R g_m^2 r^2 / K_t^2, W / N^2

    @classmethod
    def from_config(cls, config: RoverConfig) -> RoverStatics:
        r = config.rover
        k_s = r.suspension.stiffness
        k_c = config.sim.contact_stiffness
        m_link = LEG_MASS_SHARE * r.wheel_mass  # the leg link (see exudyn_model)
        mass = r.mass + 6 * (r.wheel_mass + m_link)
        # wheels and legs sit at the hubs, the chassis hub_depth above them
        cg = r.wheel_radius + r.mass * r.hub_depth / mass
        mot = r.motor
        return cls(
            wheel_xy=r.wheel_xy,
            radius=r.wheel_radius,
            mass=mass,
            cg=cg,
            k=k_s * k_c / (k_s + k_c),
            mu=r.friction,
            crr=r.rolling_resistance,
            zone=config.sim.friction_zone,
            speed=r.speed,
            power_coeff=mot.resistance
            * mot.gear_ratio**2
            * r.wheel_radius**2
            / mot.torque_constant**2,
        )


@dataclass(frozen=True)
class Stance:
    """The model's answer at M poses."""

    N: np.ndarray  # (M, 6) N, normal forces
    T: np.ndarray  # (M, 6) N, ground tractions (along the heading, > 0 driving)
    drive: np.ndarray  # (M, 6) N, motor torque / wheel radius: T + C_rr N
    omega: np.ndarray  # (M, 6) wheel speeds in units of v / r
    pitch: np.ndarray  # (M,) rad, nose up > 0
    roll: np.ndarray  # (M,) rad, left side up > 0
    tilt: np.ndarray  # (M,) rad, of the chassis plane
    hub_z: np.ndarray  # (M, 6) m
    lifted: np.ndarray  # (M, 6) bool

    @property
    def power(self) -> np.ndarray:
        """Sum of the squared drive forces per pose (N^2); times RoverStatics.power_coeff it
        is the motors' copper loss in watts."""
        return np.sum(self.drive**2, axis=1)


class QuasiStatic:
    """Evaluates stances at many poses at once."""

    def __init__(self, terrain: Terrain, statics: RoverStatics):
        self.terrain = terrain
        self.s = statics
        self.surface = terrain.sampler("heights", "grad")
        A = np.column_stack([np.ones(6), statics.wheel_xy])
        self.A = A
        self.pinv = np.linalg.pinv(A)  # (3, 6)
        self.AtA_inv = np.linalg.inv(A.T @ A)

    def wheels(self, xy: np.ndarray, e: np.ndarray) -> np.ndarray:
        """World positions (M, 6, 2) of the wheel contacts at poses xy (M, 2), headings e."""
        lat = np.stack([-e[:, 1], e[:, 0]], axis=-1)
        wx, wy = self.s.wheel_xy[:, 0], self.s.wheel_xy[:, 1]
        return xy[:, None, :] + wx[None, :, None] * e[:, None, :] + wy[None, :, None] * lat[:, None]

    def stance(self, xy: np.ndarray, e: np.ndarray, kappa: np.ndarray) -> Stance:
        """Forces and speeds at poses xy (M, 2), unit headings e (M, 2), curvature kappa (M,)
        (1/m, > 0 turning left)."""
        s = self.s
        M = len(xy)
        wp = self.wheels(xy, e)
        surf = self.surface(wp.reshape(-1, 2)).reshape(M, 6, 3)
        h, g = surf[..., 0], surf[..., 1:]
        hub = h + s.radius * np.sqrt(1.0 + g[..., 0] ** 2 + g[..., 1] ** 2)
        wx, wy = s.wheel_xy[:, 0], s.wheel_xy[:, 1]
        mask = np.ones((M, 6))
        c = hub @ self.pinv.T  # (M, 3)
        N = self._normals(hub, c, mask, self.AtA_inv[None])
        lifted = N < 0.0
        if lifted.any():
            rows = np.nonzero(lifted.any(axis=1))[0]
            mask_r = (~lifted[rows]).astype(float)
            Aw = self.A[None] * mask_r[..., None]  # (R, 6, 3)
            AtWA = np.einsum("rij,ik->rjk", Aw, self.A) + 1e-9 * np.eye(3)
            inv = np.linalg.inv(AtWA)
            c_r = np.einsum("rjk,rij,ri->rk", inv, Aw, hub[rows])
            N_r = self._normals(hub[rows], c_r, mask_r, inv)
            N[rows] = np.maximum(N_r, 0.0) * mask_r
            c[rows] = c_r
            lifted[rows] = mask_r == 0
        c1, c2 = c[:, 1], c[:, 2]
        total = s.mass * G * c1 / np.sqrt(1.0 + c1**2)  # G_x, uphill pull
        on = (~lifted).astype(float)
        share = on / np.maximum(on.sum(axis=1), 1.0)[:, None]
        T = total[:, None] * share
        yaw = kappa * s.speed
        slip = np.clip(yaw[:, None] * wx[None] / s.zone, -1.0, 1.0)
        moment = s.mu * np.sum(N * wx[None] * slip, axis=1)
        b = moment / np.maximum(np.sum(wy[None] ** 2 * on, axis=1), 1e-9)
        dT = -b[:, None] * wy[None] * on
        dT -= share * dT.sum(axis=1, keepdims=True)
        T = _friction_limited(T + dT, s.mu * N, on)
        slope = g[..., 0] * e[:, None, 0] + g[..., 1] * e[:, None, 1]
        omega = (1.0 - kappa[:, None] * wy[None]) * np.sqrt(1.0 + slope**2)
        return Stance(
            N=N,
            T=T,
            drive=T + s.crr * N,
            omega=omega,
            pitch=np.arctan(c1),
            roll=np.arctan(c2),
            tilt=np.arctan(np.sqrt(c1**2 + c2**2)),
            hub_z=hub,
            lifted=lifted,
        )

    def _normals(self, hub: np.ndarray, c: np.ndarray, mask: np.ndarray, inv: np.ndarray):
        """Normal forces of the wheels in `mask` for hub heights and a fitted plane c."""
        s = self.s
        c1, c2 = c[:, 1], c[:, 2]
        q = np.sqrt(1.0 + c1**2 + c2**2)
        Gn = s.mass * G / q
        Gx = s.mass * G * c1 / np.sqrt(1.0 + c1**2)
        Gy = s.mass * G * c2 / q
        rhs = np.column_stack([Gn, -Gx * s.cg, -Gy * s.cg])
        a = np.einsum("mjk,mk->mj", np.broadcast_to(inv, (len(hub), 3, 3)), rhs)
        resid = hub - c @ self.A.T
        return (a @ self.A.T + s.k * resid) * mask


def _friction_limited(T: np.ndarray, cap: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Tractions held within the friction limit |T_i| <= mu N_i: a wheel asked for more
    slips and gives only that, the rest going to the wheels with grip to spare (two passes
    settle it but for the rarest stances)."""
    for _ in range(2):
        held = np.clip(T, -cap, cap)
        excess = np.sum(T - held, axis=1)
        free = (np.abs(T) < cap) & (on > 0)
        T = held + free * (excess / np.maximum(free.sum(axis=1), 1))[:, None]
    return np.clip(T, -cap, cap)


def wheel_ratio(omega: np.ndarray) -> np.ndarray:
    """The lecture's f1 term from wheel speeds (..., 6), symmetrised: max(rho, 1/rho) with
    rho = sqrt(((w3/w1)^2 + (w5/w1)^2) / ((w4/w2)^2 + (w6/w2)^2)), so that 1 is level
    ground and either side running unevenly counts alike (rho alone would reward it on one
    side)."""
    w = np.maximum(np.abs(omega), 1e-9)
    left = (w[..., 2] / w[..., 0]) ** 2 + (w[..., 4] / w[..., 0]) ** 2
    right = (w[..., 3] / w[..., 1]) ** 2 + (w[..., 5] / w[..., 1]) ** 2
    rho = np.sqrt(left / right)
    return np.maximum(rho, 1.0 / rho)
