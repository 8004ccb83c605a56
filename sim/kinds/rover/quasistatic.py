"""The fast quasi-static model of the 6-wheel rover standing on the terrain, vectorised over
any number of poses: what the GA's objectives are computed from.

The rover is the Exudyn model's (see `exudyn_model`): a rigid chassis on six sprung vertical
legs, a spherical wheel on each, skid-steered. At a pose (x, y, heading) it drives at speed v
(the cruise speed unless given), accelerating at a (0 unless given), turning at yaw rate
kappa v:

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
   lifts off, and the balance is solved again without it (again while another goes negative).
5. Traction (the ground's force along the heading): climbing and accelerating need
   T_sum = G_x + (m + 6 J / r^2) a, split equally between the sides. Within a side the wheels
   share one command, so each gives its tyre's traction (secant stiffness k_i = mu N_i /
   max(zone, |w_i|), w_i its slip vector) in series with its motor's droop (a DC motor's
   line, max_wheel_torque / max_wheel_speed / r^2 N s/m): a light or scrubbing wheel takes
   less (|w_i| from the lateral slip first, then once more with the tyre's slip for those
   tractions). Rolling resistance C_rr N_i is a moment at the axle, so the motor drives
   D_i = T_i + C_rr N_i: that is what the power (f3) sees, while T_i / N_i (f2) is what the
   ground must hold. Turning, the wheels slip sideways at u_i = kappa v x_i; each wheel's
   force is Exudyn's regularised Coulomb friction on its slip vector (s_i, u_i), so traction
   and lateral scrub share one friction circle of radius mu N_i (`friction_circle`). The
   scrub's yaw moment is balanced by the sides' opposite tractions -b y_i (recentred to add
   up to T_sum), b found by false position (the scrub shrinks as the tractions fill the
   circles). No wheel gives more than mu N_i: what a nearly unloaded wheel cannot hold goes
   to the others (it would slip, as in Exudyn).
6. Wheel speeds (in units of v / r): the no-slip speed on the terrain (1 - kappa y_i)
   sqrt(1 + s_i^2) (s_i the surface's slope at the wheel along the heading) is what a
   side's command must give its gripping wheels plus their slip T_i / k_i and droop
   D_i / motor; each wheel runs at that command less its own droop, so wheels on one side
   differ by how hard each drives (and f1 differs from f4).

The suspension and steering modes (`rover.suspension`, `rover.steering`):

- rocker_bogie: the chassis plane is the linkage's (`rocker_plane`) and the loads come from
  its statics (`rocker_bogie_matrix`: the whole rover's balance, each bogie's moment, the
  differential), which are determinate: no springs, so a bump does not load its wheel; the
  tractions' moments about the pivots (one radius above the contacts) enter, so the loads
  are solved again for the tractions found.
- corner: the corner wheels steer about a centre on the middle axle's line, so no wheel
  slips sideways (no scrub, nothing to balance); all six share one command, the climb
  shared by grip across the rover, and each wheel's no-slip speed is its distance from the
  turn's centre, sqrt((1 - kappa y_i)^2 + (kappa x_i)^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.terrain import Terrain

G = 9.81
#: mass of a leg link (between the spring and the wheel), share of a wheel's mass
LEG_MASS_SHARE = 0.5
#: most root-finding steps for the side tractions that balance the scrub
ROOT_STEPS = 30
#: the balance is solved to this share of the tractions' yaw moment (N m)
ROOT_TOL = 1e-10
#: or to a bracket of this relative width on the sides' opposite share
BRACKET_TOL = 1e-4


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
    motor: float = 1e9  # N s/m, a motor's drive force per m/s of rim speed lost (its droop)
    inertia: float = 0.0  # kg, the rover's mass and its six wheels' spin (6 J / r^2)
    corner: bool = False  # corner wheels steered: no scrub, one command for all wheels
    rocker: tuple[float, float] | None = None  # m, x of the rocker and bogie pivots
    unsprung: float = 0.0  # kg per wheel that its own contact carries (wheel and leg link)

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
            inertia=mass + 6.0 * r.wheel_inertia / r.wheel_radius**2,
            motor=r.max_wheel_torque / r.max_wheel_speed / r.wheel_radius**2,
            corner=r.steering == "corner",
            rocker=r.rocker_pivots if r.suspension.kind == "rocker_bogie" else None,
            unsprung=r.wheel_mass + m_link,
        )


@dataclass(frozen=True)
class Stance:
    """The model's answer at M poses."""

    N: np.ndarray  # (M, 6) N, normal forces
    T: np.ndarray  # (M, 6) N, ground tractions (along the heading, > 0 driving)
    S: np.ndarray  # (M, 6) N, lateral scrub forces (body y, > 0 to the left)
    drive: np.ndarray  # (M, 6) N, motor torque / wheel radius: T + C_rr N
    omega: np.ndarray  # (M, 6) wheel speeds in units of v / r, the tyres' slip included
    rolling: np.ndarray  # (M, 6) the no-slip part of omega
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

    @property
    def power_turning(self) -> np.ndarray:
        """The part of `power` the sides' opposite drives make (N^2): with a_i half the
        difference of the side means, signed by side, sum D_i^2 = sum (D_i - a_i)^2 +
        sum a_i^2 exactly; the rest (`power - power_turning`) is the terrain's."""
        return turning_power(self.drive)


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
        if statics.rocker is not None:
            self.rocker_inv = np.linalg.inv(rocker_bogie_matrix(statics))

    def wheels(self, xy: np.ndarray, e: np.ndarray) -> np.ndarray:
        """World positions (M, 6, 2) of the wheel contacts at poses xy (M, 2), headings e."""
        lat = np.stack([-e[:, 1], e[:, 0]], axis=-1)
        wx, wy = self.s.wheel_xy[:, 0], self.s.wheel_xy[:, 1]
        return xy[:, None, :] + wx[None, :, None] * e[:, None, :] + wy[None, :, None] * lat[:, None]

    def stance(
        self,
        xy: np.ndarray,
        e: np.ndarray,
        kappa: np.ndarray,
        speed: np.ndarray | None = None,
        accel: np.ndarray | None = None,
    ) -> Stance:
        """Forces and speeds at poses xy (M, 2), unit headings e (M, 2), curvature kappa (M,)
        (1/m, > 0 turning left), forward speed (M,) m/s (default the cruise speed): the yaw
        rate is kappa x speed; accel (M,) m/s^2 along the heading adds the inertial pull of
        the rover and its spinning wheels."""
        s = self.s
        M = len(xy)
        v = np.full(M, s.speed) if speed is None else np.asarray(speed, float)
        wp = self.wheels(xy, e)
        surf = self.surface(wp.reshape(-1, 2)).reshape(M, 6, 3)
        h, g = surf[..., 0], surf[..., 1:]
        hub = h + s.radius * np.sqrt(1.0 + g[..., 0] ** 2 + g[..., 1] ** 2)
        wx, wy = s.wheel_xy[:, 0], s.wheel_xy[:, 1]
        if s.rocker is not None:
            c = rocker_plane(hub, s)
            N, lifted = self._rocker_normals(c, np.zeros((M, 6)))
            rows = np.zeros(0, int)
        else:
            c = hub @ self.pinv.T  # (M, 3)
            N = self._normals(hub, c, np.ones((M, 6)), self.AtA_inv[None])
            lifted = N < 0.0
            rows = np.nonzero(lifted.any(axis=1))[0]
        # a wheel pushed below zero by the re-solve lifts too: solve again without it
        for _ in range(5):
            if len(rows) == 0:
                break
            mask_r = (~lifted[rows]).astype(float)
            Aw = self.A[None] * mask_r[..., None]  # (R, 6, 3)
            AtWA = np.einsum("rij,ik->rjk", Aw, self.A) + 1e-9 * np.eye(3)
            inv = np.linalg.inv(AtWA)
            c_r = np.einsum("rjk,rij,ri->rk", inv, Aw, hub[rows])
            N_r = self._normals(hub[rows], c_r, mask_r, inv)
            N[rows] = np.maximum(N_r, 0.0) * mask_r
            c[rows] = c_r
            again = (N_r < 0.0) & (mask_r > 0)
            lifted[rows] |= again
            rows = rows[again.any(axis=1)]
        c1, c2 = c[:, 1], c[:, 2]
        total = s.mass * G * c1 / np.sqrt(1.0 + c1**2)  # G_x, uphill pull
        if accel is not None:
            total = total + s.inertia * np.asarray(accel, float)
        on = (~lifted).astype(float)
        share = on / np.maximum(on.sum(axis=1), 1.0)[:, None]
        base = total[:, None] * share
        yaw = kappa * v
        # lateral slip of each wheel, m/s; steered corner wheels roll where they go
        u = np.zeros((M, 6)) if s.corner else yaw[:, None] * wx[None]
        if s.rocker is not None:  # the loads with the tractions' moments on the bogies
            T0 = self._tractions(N, on, base, share, total, u)[0]
            N, lifted = self._rocker_normals(c, T0)
            on = (~lifted).astype(float)
            share = on / np.maximum(on.sum(axis=1), 1.0)[:, None]
            base = total[:, None] * share
        T, k, grip = self._tractions(N, on, base, share, total, u)
        if s.rocker is not None:  # the loads that hold these tractions (they barely move)
            N = np.where(lifted, 0.0, self._rocker_normals(c, T)[0])
        S, _ = friction_circle(T, u, s.mu * N, s.zone)
        slope = g[..., 0] * e[:, None, 0] + g[..., 1] * e[:, None, 1]
        # the wheels' ground speeds in a turn about a centre on the middle axle's line:
        # across the track only when skidding, along the steered heading when steered
        plan = 1.0 - kappa[:, None] * wy[None]
        if s.corner:
            plan = np.sqrt(plan**2 + (kappa[:, None] * wx[None]) ** 2)
        rolling = plan * np.sqrt(1.0 + slope**2)
        drive = T + s.crr * N
        # rim speeds: the command less each motor's droop drive / motor; the command is
        # what the gripping wheels need (ground speed + tyre slip T / k + droop), one per
        # side when skidding, one for the rover (times each wheel's plan speed) when steered
        need = rolling * v[:, None] + T / np.maximum(k, 1e-12) + drive / s.motor
        if s.corner:
            scale = np.sum(grip * need * plan, 1) / np.maximum(np.sum(grip * plan**2, 1), 1e-12)
            command = scale[:, None] * plan
        else:
            left = wy > 0
            command = _side_sums(grip * need, left) / np.maximum(_side_sums(grip, left), 1e-12)
        omega = (command - drive / s.motor) / np.where(np.abs(v) > 1e-6, v, 1e-6)[:, None]
        return Stance(
            N=N,
            T=T,
            S=S,
            drive=drive,
            omega=omega,
            rolling=rolling,
            pitch=np.arctan(c1),
            roll=np.arctan(c2),
            tilt=np.arctan(np.sqrt(c1**2 + c2**2)),
            hub_z=hub,
            lifted=lifted,
        )

    def _tractions(
        self,
        N: np.ndarray,
        on: np.ndarray,
        base: np.ndarray,
        share: np.ndarray,
        total: np.ndarray,
        u: np.ndarray,
    ) -> tuple[np.ndarray, ...]:
        """Tractions (M, 6) for loads N and lateral slips u, with each wheel's tyre
        stiffness k and its grip (tyre in series with motor) that shares them."""
        s = self.s
        wx, wy = s.wheel_xy[:, 0], s.wheel_xy[:, 1]
        cap = s.mu * N
        # a side's wheels share one command: each gives the traction of its tyre (secant
        # stiffness k = mu N / max(zone, |w|), w its slip vector) in series with its motor's
        # droop, so a light or scrubbing wheel takes less of its side's traction; |w| from
        # the lateral slip first, then once more with the tyre's slip for those tractions
        left = wy > 0

        def grips(w_abs: np.ndarray, r: slice | np.ndarray) -> tuple[np.ndarray, ...]:
            k = cap[r] / np.maximum(s.zone, w_abs)
            grip = on[r] * k * s.motor / (k + s.motor)
            # one command per side when skidding, one for all six when steered
            sums = grip.sum(1, keepdims=True) if s.corner else _side_sums(grip, left)
            return k, grip, grip / np.maximum(sums, 1e-12)

        every = slice(None)
        k, grip, within = grips(np.abs(u), every)
        if s.corner:  # no scrub to balance: the climb shared by grip
            T = _friction_limited(total[:, None] * within, cap, on)
            return T, k, grip
        T = _balance(base, share, on, within, cap, u, s.zone, wx, wy, left)
        w_abs = np.hypot(friction_circle(T, u, cap, s.zone)[1], u)
        # the second pass changes only the rows where a slip vector left the zone
        r2 = np.nonzero(np.any(np.maximum(s.zone, w_abs) != np.maximum(s.zone, np.abs(u)), 1))[0]
        if len(r2):
            k[r2], grip[r2], within[r2] = grips(w_abs[r2], r2)
            T[r2] = _balance(
                base[r2], share[r2], on[r2], within[r2], cap[r2], u[r2], s.zone, wx, wy, left
            )
        return T, k, grip

    def _gravity(self, c: np.ndarray) -> tuple[np.ndarray, ...]:
        """For fitted planes c (slopes c1 along x, c2 along y): the plane's normal length q
        and the weight's components normal to it (Gn) and down the slopes (Gx, Gy)."""
        c1, c2 = c[:, 1], c[:, 2]
        q = np.sqrt(1.0 + c1**2 + c2**2)
        weight = self.s.mass * G
        return q, weight / q, weight * c1 / np.sqrt(1.0 + c1**2), weight * c2 / q

    def _rocker_normals(self, c: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Loads (M, 6) of the rocker-bogie on the chassis plane c holding tractions T, and
        which wheels lift (a negative load, set to 0: the mechanism then sags onto the
        others, which this statics does not follow)."""
        s = self.s
        q, Gn, Gx, Gy = self._gravity(c)
        rhs = rocker_bogie_rhs(s, Gn, Gx, Gy, T, s.unsprung * G / q)
        N = rhs @ self.rocker_inv.T
        lifted = N < 0.0
        return np.maximum(N, 0.0), lifted

    def _normals(self, hub: np.ndarray, c: np.ndarray, mask: np.ndarray, inv: np.ndarray):
        """Normal forces of the wheels in `mask` for hub heights and a fitted plane c."""
        s = self.s
        _, Gn, Gx, Gy = self._gravity(c)
        rhs = np.column_stack([Gn, -Gx * s.cg, -Gy * s.cg])
        a = np.einsum("mjk,mk->mj", np.broadcast_to(inv, (len(hub), 3, 3)), rhs)
        resid = hub - c @ self.A.T
        return (a @ self.A.T + s.k * resid) * mask


def rocker_plane(hub: np.ndarray, s: RoverStatics) -> np.ndarray:
    """The chassis plane z = c0 + c1 x + c2 y (M, 3) a rocker-bogie takes on hubs at heights
    hub (M, 6): each bogie's pivot on the line through its two hubs, each rocker on the line
    through its front hub and its bogie's pivot, the chassis pitched by the rockers' mean
    slope (the differential) and rolled by their pivots' heights."""
    assert s.rocker is not None
    xp, xb = s.rocker
    (xf, yl), (xm, _), (xr, _) = s.wheel_xy[0], s.wheel_xy[2], s.wheel_xy[4]
    yr = s.wheel_xy[1, 1]
    zf, zm, zr = hub[:, 0:2], hub[:, 2:4], hub[:, 4:6]  # (M, 2) each: left, right
    zb = zm + (zr - zm) * (xb - xm) / (xr - xm)
    slope = (zb - zf) / (xb - xf)  # (M, 2): left, right
    zp = zf + slope * (xp - xf)
    c1 = slope.mean(axis=1)
    c2 = (zp[:, 0] - zp[:, 1]) / (yl - yr)
    c0 = zp.mean(axis=1) - c1 * xp
    return np.column_stack([c0, c1, c2])


def rocker_bogie_matrix(s: RoverStatics) -> np.ndarray:
    """The rocker-bogie's statics A N = b (6 x 6), rows: the loads' sum, their moments about
    the body's y and x axes, each bogie's moment about its pivot, and the differential (the
    two rockers' moments equal). Pivots at the hubs' height, tractions at the contacts one
    radius below. Statically determinate: the loads do not depend on the terrain's unevenness,
    only on the plane's tilt and the tractions."""
    assert s.rocker is not None
    xp, xb = s.rocker
    x, y = s.wheel_xy[:, 0], s.wheel_xy[:, 1]
    A = np.zeros((6, 6))
    A[0] = 1.0
    A[1] = x
    A[2] = y
    for row, (m, r) in ((3, (2, 4)), (4, (3, 5))):
        A[row, m], A[row, r] = -(x[m] - xb), -(x[r] - xb)
    A[5, 0], A[5, 1] = -(x[0] - xp), x[1] - xp
    A[5, [2, 4]] = -(xb - xp)
    A[5, [3, 5]] = xb - xp
    return A


def rocker_bogie_rhs(
    s: RoverStatics, Gn: np.ndarray, Gx: np.ndarray, Gy: np.ndarray, T: np.ndarray, W: np.ndarray
) -> np.ndarray:
    """The right-hand side b (M, 6) of `rocker_bogie_matrix` for the load normal to the
    plane Gn, the pulls along it Gx, Gy (at `cg`), tractions T (M, 6) and each wheel's own
    weight normal to the plane W (it bears on its contact directly, not through the arms)."""
    assert s.rocker is not None
    _, xb = s.rocker
    x = s.wheel_xy[:, 0]
    r = s.radius
    b = np.zeros((len(Gn), 6))
    b[:, 0] = Gn
    b[:, 1] = -Gx * s.cg
    b[:, 2] = -Gy * s.cg
    for row, (m, rr) in ((3, (2, 4)), (4, (3, 5))):
        b[:, row] = r * (T[:, m] + T[:, rr]) - W * ((x[m] - xb) + (x[rr] - xb))
    b[:, 5] = r * (T[:, 0] - T[:, 1])
    return b


def _balance(
    base: np.ndarray,
    share: np.ndarray,
    on: np.ndarray,
    within: np.ndarray,
    cap: np.ndarray,
    u: np.ndarray,
    zone: float,
    wx: np.ndarray,
    wy: np.ndarray,
    left: np.ndarray,
) -> np.ndarray:
    """The tractions (M, 6) whose sides' opposite shares b y_i balance the scrub's yaw
    moment: base the climbing share, `within` each wheel's part of its side."""
    M = len(base)
    y2 = np.maximum(np.sum(wy[None] ** 2 * on, axis=1), 1e-9)

    def tractions(b: np.ndarray, r: slice | np.ndarray = slice(None)) -> np.ndarray:
        """Tractions of rows r with the sides' opposite share b y_i."""
        dT = -b[:, None] * wy[None] * on[r]
        dT -= share[r] * dT.sum(axis=1, keepdims=True)
        T = _side_sums(base[r] + dT, left) * within[r]
        return _friction_limited(T, cap[r], on[r])

    def scrub_moment(T: np.ndarray, r: slice | np.ndarray = slice(None)) -> np.ndarray:
        return -np.sum(wx[None] * friction_circle(T, u[r], cap[r], zone)[0], axis=1)

    # the sides' opposite tractions b y_i balance the scrub's yaw moment, which shrinks
    # as the tractions take up more of each wheel's friction circle
    def unbalanced(b: np.ndarray, r: slice | np.ndarray = slice(None)) -> np.ndarray:
        """The tractions' yaw moment less the scrub's: rises through 0 (the tractions'
        moment grows with b while the scrub's shrinks, their circles fuller)."""
        T = tractions(b, r)
        return -np.sum(wy[None] * T, axis=1) - scrub_moment(T, r)

    # the answer where the scrub does not shrink (every slip vector inside the zone), b0 =
    # M(0) / y2, settles most rows at once; the others by Illinois false position between
    # 0 and b0 (or 2 b0 where wheels off the ground tilt the recentring), each step on the
    # rows not yet balanced
    lo, b0 = np.zeros(M), scrub_moment(tractions(np.zeros(M))) / y2
    f_lo, f_hi = unbalanced(lo), unbalanced(b0)
    hi = b0.copy()
    wide = np.sign(f_hi) == np.sign(f_lo)
    if wide.any():
        hi[wide] = 2.0 * b0[wide]
        f_hi[wide] = unbalanced(hi[wide], np.nonzero(wide)[0])
    # no balance within reach (every wheel slipping: the rover skids round): the end
    # that comes closest
    b = np.where(np.abs(f_hi) < np.abs(f_lo), hi, lo)
    done = np.abs(f_hi) <= ROOT_TOL * (1.0 + np.abs(hi) * y2)
    act = np.nonzero((np.sign(f_lo) != np.sign(f_hi)) & (f_lo != 0) & ~done)[0]
    last = np.zeros(M)  # +1: lo was replaced last step, -1: hi
    for _ in range(ROOT_STEPS):
        if len(act) == 0:
            break
        gap = f_hi[act] - f_lo[act]
        x = (lo[act] * f_hi[act] - hi[act] * f_lo[act]) / np.where(gap == 0, 1.0, gap)
        f = unbalanced(x, act)
        b[act] = x
        new_lo = np.sign(f) == np.sign(f_lo[act])
        # the end that stays is halved when it stayed last time too (Illinois)
        f_hi[act] = np.where(new_lo & (last[act] > 0), 0.5 * f_hi[act], f_hi[act])
        f_lo[act] = np.where(~new_lo & (last[act] < 0), 0.5 * f_lo[act], f_lo[act])
        lo[act] = np.where(new_lo, x, lo[act])
        f_lo[act] = np.where(new_lo, f, f_lo[act])
        hi[act] = np.where(new_lo, hi[act], x)
        f_hi[act] = np.where(new_lo, f_hi[act], f)
        last[act] = np.where(new_lo, 1.0, -1.0)
        # a row is done once balanced, or once its bracket is this narrow (where the
        # moment jumps across zero, a wheel reaching its friction limit, it never balances)
        wide_open = np.abs(hi[act] - lo[act]) > BRACKET_TOL * (np.abs(lo[act]) + np.abs(hi[act]))
        act = act[(np.abs(f) > ROOT_TOL * (1.0 + np.abs(x) * y2[act])) & wide_open]
    T = tractions(b)
    return T


def _side_sums(a: np.ndarray, left: np.ndarray) -> np.ndarray:
    """Per wheel, the sum of a (M, 6) over the wheels on its side."""
    return np.where(left[None], a[:, left].sum(1)[:, None], a[:, ~left].sum(1)[:, None])


def turning_power(drive: np.ndarray) -> np.ndarray:
    """sum_i a_i^2 of drives (..., 6) in the wheel order of `wheel_xy` (left, right per axle):
    a = (mean left - mean right) / 2, +a on the left, -a on the right. The cross term of
    D_i - a_i with a_i vanishes because both sides' remainders have the same sum."""
    left, right = drive[..., 0::2], drive[..., 1::2]
    a = 0.5 * (left.mean(axis=-1) - right.mean(axis=-1))
    return 6.0 * a**2


def friction_circle(
    T: np.ndarray, u: np.ndarray, cap: np.ndarray, zone: float
) -> tuple[np.ndarray, np.ndarray]:
    """Lateral force S and longitudinal slip s (m/s) of wheels holding traction T while
    slipping sideways at u, under regularised Coulomb friction on the slip vector w = (s, u)
    (Exudyn's contact): force = cap min(|w| / zone, 1) w / |w| against the slip. Below the
    zone S = -cap u / zone and s = T zone / cap; beyond it the force lies on the circle,
    |S| = sqrt(cap^2 - T^2) and s = T |u| / |S|. A wheel at its cap (|T| = cap) slips
    longitudinally and holds nothing sideways."""
    F = np.maximum(cap, 1e-12)
    s_lin = T * zone / F
    linear = s_lin**2 + u**2 <= zone**2
    side = np.sqrt(np.maximum(F**2 - T**2, 0.0))
    S = np.where(linear, -F * u / zone, -np.sign(u) * side)
    s_sat = T * np.abs(u) / np.maximum(side, 1e-9 * F)
    slip = np.where(
        linear, s_lin, np.clip(s_sat, -10.0 * zone - np.abs(u), 10.0 * zone + np.abs(u))
    )
    held = cap > 0
    return np.where(held, S, 0.0), np.where(held, slip, 0.0)


def _friction_limited(T: np.ndarray, cap: np.ndarray, on: np.ndarray) -> np.ndarray:
    """Tractions held within the friction limit |T_i| <= mu N_i: a wheel asked for more
    slips and gives only that, the rest going to the wheels with grip to spare (two passes
    settle it but for the rarest stances)."""
    over = np.nonzero(np.any(np.abs(T) > cap, axis=1))[0]  # the other rows hold as asked
    if len(over) == 0:
        return T
    T = T.copy()
    t, c, o = T[over], cap[over], on[over]
    for _ in range(2):
        held = np.clip(t, -c, c)
        excess = np.sum(t - held, axis=1)
        free = (np.abs(t) < c * (1.0 - 1e-9)) & (o > 0)  # at the cap within rounding
        t = held + free * (excess / np.maximum(free.sum(axis=1), 1))[:, None]
    T[over] = np.clip(t, -c, c)
    return T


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
