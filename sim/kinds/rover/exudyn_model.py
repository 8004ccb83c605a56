"""The rover in Exudyn: a suspended chassis on six wheels driving over the terrain mesh.

Model
-----
* One `ObjectKinematicTree` (minimal coordinates, explicit integration): a floating base of
  three prismatic and three revolute joints (x, y, z, yaw, pitch, roll; R = Rz Ry Rx), the
  chassis on the last; per wheel a prismatic leg along the chassis z axis (the suspension,
  spring and damper as the tree's built-in joint PD about a preload offset that carries a
  sixth of the chassis at rest) and the wheel on it, a revolute joint about the axle (y). So
  18 coordinates. With `rover.suspension: rocker_bogie` the legs hang from the linkage
  instead: per side a rocker (revolute about y at `rocker_pivots`, hub height) carrying the
  front leg and a bogie (revolute at its rear end) carrying the middle and rear legs; the
  right rocker's joint frame is turned half a turn about x, so the differential (the two
  rockers at opposite angles) is q_left = q_right, held by a stiff torsion spring between the
  two coordinates (`ObjectConnectorCoordinateSpringDamper`): a closed loop as a constraint
  is what the explicit solver cannot take. With `rover.steering: corner` a revolute joint
  about z between each corner leg and its wheel steers it, held by the tree's PD at the
  commanded angle (a servo).
* Wheels are spheres (`MarkerKinematicTreeRigid` on the wheel links) in one `GeneralContact`
  with the terrain's triangles: penalty normal force, regularised Coulomb friction
  (`friction_zone`), so traction and skid-steering scrub come from the contact itself.
* Motors: each wheel's joint velocity control with gain D = max_wheel_torque /
  max_wheel_speed about the commanded speed, a DC motor's linear torque-speed line (stall
  torque at full command on a blocked wheel). Commands are clipped to +-max_wheel_speed and,
  at each control step, to within max_wheel_speed of the wheel's speed, so |torque| <=
  max_wheel_torque there; between control steps it follows the motor law.
* Stepping: one `SolveDynamic` (ExplicitEuler, `sim.step`) for the whole run; a pre-step
  function that only compares times except at control instants, where it reads the state,
  calls `controller(step, t, obs) -> {"wheels": [w1..w6]}` (rad/s; with corner steering
  also "steer": four angles) and sets the speeds.

Measurements per control step: the contact's generalised forces on the tree coordinates
(`GetSystemODE2RhsContactForces`) give each wheel's traction T = -Q_axle / r and its normal
force N = Q_leg (the contact force along the leg); the motor torque is the control law at the
current state; the contact point is the hub less one radius along the mesh normal.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np
from scipy.spatial.transform import Rotation

from sim.core.exudyn_solve import solve_dynamic
from sim.kinds.rover.config import RoverConfig
from sim.kinds.rover.quasistatic import LEG_MASS_SHARE, G
from sim.kinds.rover.terrain import Mesh, Terrain, mesh

JT = exu.JointType
BASE = 6  # floating-base coordinates: x, y, z, yaw, pitch, roll
#: mass of a rocker and of a bogie (rocker_bogie), share of the chassis mass (taken from it;
#: small, as the quasi-static model lumps it into the chassis)
ARM_MASS_SHARE = 0.003
#: kg m^2, a rocker's and a bogie's own inertia
ARM_INERTIA = 0.1
#: s, the differential bar's damping over its stiffness
DIFFERENTIAL_DAMPING = 1e-3
#: N m/rad, the corner wheels' steering servos
STEER_STIFFNESS = 150.0
#: largest mesh side (vertices) when `sim.mesh` is not given
MAX_MESH_SIDE = 256

Controller = Callable[[int, float, dict[str, Any]], dict[str, Any]]


@dataclass
class TreeState:
    t: float
    q: np.ndarray  # tree coordinates (18; +4 with corner steering, +4 with a rocker-bogie)
    v: np.ndarray
    Q: np.ndarray  # generalised contact forces on them


class RoverWorld:
    """Builds the Exudyn model; `run` integrates it, calling `on_control(state)` each
    control step."""

    def __init__(self, config: RoverConfig, terrain: Terrain, start: np.ndarray, heading: float):
        self.config = config
        r = config.rover
        self.r = r.wheel_radius
        self.h = config.sim.step
        self.dt = 1.0 / config.sim.control_hz
        spacing = config.sim.mesh
        if spacing is None:
            side = max(terrain.shape)
            spacing = terrain.resolution * max(1, math.ceil(side / MAX_MESH_SIDE))
        self.mesh: Mesh = mesh(terrain, spacing)
        self.wheel_xy = r.wheel_xy
        self.d_motor = r.max_wheel_torque / r.max_wheel_speed
        self.w_max = r.max_wheel_speed
        self.m_leg = LEG_MASS_SHARE * r.wheel_mass
        self.mass = r.mass + 6 * (r.wheel_mass + self.m_leg)

        sc = exu.SystemContainer()
        self._sc = sc
        mbs = sc.AddSystem()
        self.mbs = mbs
        ground = mbs.AddObject(eii.ObjectGround())
        m_ground = mbs.AddMarker(eii.MarkerBodyRigid(bodyNumber=ground))
        gc = mbs.AddGeneralContact()
        gc.verboseMode = 0
        gc.sphereSphereContact = False
        gc.SetFrictionPairings(np.array([[r.friction]]))
        gc.frictionProportionalZone = config.sim.friction_zone
        gc.computeContactForces = True  # explicit solvers skip them otherwise (we read them)
        pts, tris = self.mesh.points, self.mesh.triangles
        sx, sy = terrain.extent
        zlo, zhi = float(pts[:, 2].min()), float(pts[:, 2].max())
        gc.SetSearchTreeBox(pMin=[-1.0, -1.0, zlo - 2.0], pMax=[sx + 1.0, sy + 1.0, zhi + 3.0])
        gc.SetSearchTreeCellSize(
            numberOfCells=[max(4, min(128, round(sx))), max(4, min(128, round(sy))), 1]
        )
        k_side = 2.0 * config.sim.contact_stiffness  # the two sides combine in series
        d_side = 0.5 * config.sim.contact_damping  # and in parallel
        gc.AddTrianglesRigidBodyBased(
            rigidBodyMarkerIndex=m_ground,
            contactStiffness=k_side,
            contactDamping=d_side,
            frictionMaterialIndex=0,
            pointList=pts.tolist(),
            triangleList=tris.tolist(),
            staticTriangles=True,
        )

        types = [JT.PrismaticX, JT.PrismaticY, JT.PrismaticZ, JT.RevoluteZ, JT.RevoluteY]
        types.append(JT.RevoluteX)
        parents = [-1, 0, 1, 2, 3, 4]
        offsets = [[0.0, 0.0, 0.0]] * BASE
        transforms = [np.eye(3)] * BASE
        self.rocker_bogie = r.suspension.kind == "rocker_bogie"
        self.corner = r.steering == "corner"
        arm = ARM_MASS_SHARE * r.mass if self.rocker_bogie else 0.0
        chassis = r.mass - 4.0 * arm  # the rockers' and bogies' mass is the chassis'
        masses = [0.0] * 5 + [chassis]
        a, b, c = r.chassis_size
        box = chassis / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        inertias = [np.zeros((3, 3))] * 5 + [box]
        J = r.wheel_inertia
        jw = 0.5 * J  # about a diameter, for a disc-like wheel
        self.leg_idx, self.wheel_idx, self.steer_idx = [], [], []
        self.rocker_idx, self.bogie_idx = [], []
        self.steered = [i for i in range(6) if i // 2 != 1]  # front and rear axles

        def link(kind, parent, offset, mass, inertia, transform=None) -> int:
            types.append(kind)
            parents.append(parent)
            offsets.append([float(x) for x in offset])
            masses.append(mass)
            inertias.append(inertia)
            transforms.append(np.eye(3) if transform is None else transform)
            return len(types) - 1

        flip = np.diag([1.0, -1.0, -1.0])  # R_x(pi): the right rocker turns the other way
        # per wheel: the link its leg hangs from and the leg's offset there
        mounts: list[tuple[int, list[float], np.ndarray | None]] = []
        if self.rocker_bogie:
            xp, xb = r.rocker_pivots
            arm_i = np.eye(3) * ARM_INERTIA
            for side, sy in ((0, 1.0), (1, -1.0)):
                y = sy * 0.5 * r.track
                tr = None if side == 0 else flip
                rk = link(JT.RevoluteY, 5, [xp, y, -r.hub_depth], arm, arm_i, tr)
                bg = link(JT.RevoluteY, rk, [xb - xp, 0.0, 0.0], arm, arm_i, tr)
                self.rocker_idx.append(rk)
                self.bogie_idx.append(bg)
            for i, (wx, _) in enumerate(self.wheel_xy):
                side, axle = i % 2, i // 2
                tr = None if side == 0 else flip
                if axle == 0:  # the front wheel on its rocker
                    mounts.append((self.rocker_idx[side], [wx - xp, 0.0, 0.0], tr))
                else:
                    mounts.append((self.bogie_idx[side], [wx - xb, 0.0, 0.0], None))
        else:
            for wx, wy in self.wheel_xy:
                mounts.append((5, [wx, wy, -r.hub_depth], None))
        for i, (parent, offset, tr) in enumerate(mounts):
            leg = link(JT.PrismaticZ, parent, offset, self.m_leg, np.eye(3) * 1e-3, tr)
            self.leg_idx.append(leg)
            hub = leg
            if self.corner and i in self.steered:
                hub = link(JT.RevoluteZ, leg, [0.0, 0.0, 0.0], 0.0, np.zeros((3, 3)))
                self.steer_idx.append(hub)
            self.wheel_idx.append(
                link(JT.RevoluteY, hub, [0, 0, 0], r.wheel_mass, np.diag([jw, J, jw]))
            )
        n = len(types)
        self.n = n
        P = np.zeros(n)
        D = np.zeros(n)
        self.q_off = np.zeros(n)
        k_s, c_s = r.suspension.stiffness, r.suspension.damping
        P[self.leg_idx] = k_s
        D[self.leg_idx] = c_s
        # the spring pushes the wheel down with a sixth of the chassis' weight at s = 0
        self.q_off[self.leg_idx] = -r.mass * G / 6.0 / k_s
        D[self.wheel_idx] = self.d_motor
        # steering servos: stiff against the scrub's small moment about the steering axis,
        # about critically damped on the wheel's inertia about its diameter
        P[self.steer_idx] = STEER_STIFFNESS
        D[self.steer_idx] = 2.0 * math.sqrt(STEER_STIFFNESS * jw)
        self.v_off = np.zeros(n)
        self.f_joint = np.zeros(n)

        q0 = self._initial(terrain, start, heading)
        node = mbs.AddNode(
            eii.NodeGenericODE2(
                referenceCoordinates=[0.0] * n,
                initialCoordinates=q0.tolist(),
                initialCoordinates_t=[0.0] * n,
                numberOfODE2Coordinates=n,
            )
        )
        self.tree = mbs.AddObject(
            eii.ObjectKinematicTree(
                nodeNumber=node,
                jointTypes=types,
                linkParents=parents,
                jointTransformations=exu.Matrix3DList(transforms),
                jointOffsets=exu.Vector3DList(offsets),
                linkInertiasCOM=exu.Matrix3DList(inertias),
                linkCOMs=exu.Vector3DList([[0.0, 0.0, 0.0]] * n),
                linkMasses=masses,
                gravity=[0.0, 0.0, -G],
                jointPControlVector=P.tolist(),
                jointDControlVector=D.tolist(),
                jointPositionOffsetVector=self.q_off.tolist(),
                jointVelocityOffsetVector=self.v_off.tolist(),
                jointForceVector=self.f_joint.tolist(),
            )
        )
        for w in self.wheel_idx:
            mk = mbs.AddMarker(
                eii.MarkerKinematicTreeRigid(
                    objectNumber=self.tree, linkNumber=w, localPosition=[0, 0, 0]
                )
            )
            gc.AddSphereWithMarker(
                mk,
                radius=self.r,
                contactStiffness=k_side,
                contactDamping=d_side,
                frictionMaterialIndex=0,
            )
        self.gc = gc
        if self.rocker_bogie:
            # the differential bar: q_left = q_right' (= -theta_right), a stiff torsion spring
            # with a little damping (more makes explicit Euler diverge at once), in place of
            # a closed loop the explicit solver cannot take
            mk = [
                mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=i))
                for i in self.rocker_idx
            ]
            k_d = r.suspension.differential_stiffness
            mbs.AddObject(
                eii.ObjectConnectorCoordinateSpringDamper(
                    markerNumbers=mk, stiffness=k_d, damping=DIFFERENTIAL_DAMPING * k_d
                )
            )
        mbs.Assemble()
        self.i0 = mbs.GetNodeODE2Index(node)
        self.commands = np.zeros(6)

    def _initial(self, terrain: Terrain, start: np.ndarray, heading: float) -> np.ndarray:
        """Coordinates with every wheel just touching the mesh under it: the chassis tilted
        as the plane through the hubs, each leg set to put its hub one radius off the
        facet below it (twice, as tilting moves the hubs sideways a little)."""
        cfg = self.config.rover
        e = np.array([math.cos(heading), math.sin(heading)])
        lat = np.array([-e[1], e[0]])
        wp = start + self.wheel_xy[:, :1] * e + self.wheel_xy[:, 1:] * lat
        h, nrm = self.mesh.height(wp)
        hub = h + self.r / nrm[:, 2]
        A = np.column_stack([np.ones(6), self.wheel_xy])
        c, *_ = np.linalg.lstsq(A, hub, rcond=None)
        q = np.zeros(self.n)
        pitch, roll = -math.atan(c[1]), math.atan(c[2])
        q[:BASE] = [start[0], start[1], c[0] + cfg.hub_depth, heading, pitch, roll]
        axis = self.rotation(q).as_matrix()[:, 2]  # the legs' direction
        for _ in range(3):
            hubs = self.hubs(q)
            h, nrm = self.mesh.height(hubs[:, :2])
            # distance of each hub from its facet's plane, moved along the leg axis
            gap = np.einsum("ij,ij->i", hubs - np.column_stack([hubs[:, :2], h]), nrm) - self.r
            q[self.leg_idx] -= gap / (nrm @ axis)
        return q

    # -- state and actuation -------------------------------------------------------------
    def read(self, t: float) -> TreeState:
        sd = self.mbs.systemData
        sl = slice(self.i0, self.i0 + self.n)
        q = np.asarray(sd.GetODE2Coordinates())[sl].copy()
        v = np.asarray(sd.GetODE2Coordinates_t())[sl].copy()
        Q = np.asarray(self.gc.GetSystemODE2RhsContactForces())
        # empty before the first contact computation (t = 0)
        Q = Q[sl].copy() if len(Q) >= self.i0 + self.n else np.zeros(self.n)
        return TreeState(t=t, q=q, v=v, Q=Q)

    def set_wheels(self, omega: np.ndarray, measured: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Command wheel speeds (6,), clipped to the speed limit and, by the motor law, to
        the torque limit at the measured speeds; returns what was set. Rolling resistance,
        crr N r against the wheel's spin (smoothed below 0.1 rad/s), is set with it as a
        joint torque held over the control step."""
        w = np.clip(np.asarray(omega, float), -self.w_max, self.w_max)
        w = np.clip(w, measured - self.w_max, measured + self.w_max)
        self.commands = w
        self.v_off[self.wheel_idx] = w
        self.mbs.SetObjectParameter(self.tree, "jointVelocityOffsetVector", self.v_off.tolist())
        crr = self.config.rover.rolling_resistance
        if crr > 0:
            tau = -crr * np.maximum(normal, 0.0) * self.r * np.tanh(measured / 0.1)
            self.f_joint[self.wheel_idx] = tau
            self.mbs.SetObjectParameter(self.tree, "jointForceVector", self.f_joint.tolist())
        return w

    # -- integration -----------------------------------------------------------------------
    def run(
        self,
        duration: float,
        on_control: Callable[[TreeState], bool],
        on_sample: Callable[[float, np.ndarray, np.ndarray], None] | None = None,
        sample_every: int = 4,
    ) -> bool:
        """Integrate up to `duration`; `on_control` runs at t = 0, dt, 2 dt, ... and returns
        False to stop; `on_sample(t, q, v)` sees the coordinates every `sample_every`
        integration steps (energy and contact checks finer than the control rate). Returns
        the solver's success flag."""
        h, dt = self.h, self.dt
        nxt = [0.0]
        k = [0]
        count = [0]
        sd = self.mbs.systemData
        sl = slice(self.i0, self.i0 + self.n)

        def pre_step(mbs_, t_end: float) -> bool:
            t = t_end - h  # the state seen here is at the start of the step
            count[0] += 1
            if t < nxt[0] - 0.5 * h:
                if on_sample is not None and count[0] % sample_every == 0:
                    q = np.asarray(sd.GetODE2Coordinates())[sl]
                    v = np.asarray(sd.GetODE2Coordinates_t())[sl]
                    on_sample(t, q, v)
                return True
            state = self.read(k[0] * dt)
            k[0] += 1
            nxt[0] = k[0] * dt
            return bool(on_control(state))

        n_steps = math.ceil(duration / h - 1e-9)
        ss = exu.SimulationSettings()
        ss.solution.file.write = False
        ss.solution.sensors.writePeriod = 1e9
        ss.timeIntegration.numberOfSteps = n_steps
        ss.timeIntegration.endTime = n_steps * h
        ss.timeIntegration.verboseMode = 0
        ss.timeIntegration.explicit.computeEndOfStepAccelerations = False
        ss.timeIntegration.explicit.computeMassMatrixInversePerBody = True
        ss.show.computationTime = False
        ss.parallel.numberOfThreads = 1
        # exceptions of the control code and Ctrl-C surface after the solver stops
        return solve_dynamic(self.mbs, ss, exu.DynamicSolverType.ExplicitEuler, pre_step)

    # -- geometry of a state ---------------------------------------------------------------
    def rotation(self, q: np.ndarray) -> Rotation:
        return Rotation.from_euler("ZYX", [q[3], q[4], q[5]])

    def hubs(self, q: np.ndarray) -> np.ndarray:
        """World positions (6, 3) of the wheel hubs."""
        R = self.rotation(q).as_matrix()
        return q[:3] + self.hubs_local(q) @ R.T

    def hubs_local(self, q: np.ndarray) -> np.ndarray:
        """Hub positions (6, 3) in the chassis frame: under the chassis on their legs, or
        with a rocker-bogie, on legs hanging from the rockers and bogies (the right rocker's
        coordinate turns about -y: see the tree's flipped joint frame)."""
        r = self.config.rover
        legs = q[self.leg_idx]
        if not self.rocker_bogie:
            return np.column_stack([self.wheel_xy, -r.hub_depth + legs])
        xp, xb = r.rocker_pivots
        out = np.zeros((6, 3))
        for i, (wx, wy) in enumerate(self.wheel_xy):
            side, axle = i % 2, i // 2
            sign = 1.0 if side == 0 else -1.0
            rock = sign * q[self.rocker_idx[side]]
            pivot = np.array([xp, wy, -r.hub_depth])
            if axle == 0:
                out[i] = pivot + _ry(rock) @ [wx - xp, 0.0, legs[i]]
            else:
                bogie = pivot + _ry(rock) @ [xb - xp, 0.0, 0.0]
                turn = rock + q[self.bogie_idx[side]]
                out[i] = bogie + _ry(turn) @ [wx - xb, 0.0, legs[i]]
        return out

    def set_steering(self, angles: np.ndarray) -> np.ndarray:
        """Steering angles (4,) of the corner wheels (front left, front right, rear left,
        rear right; rad, > 0 to the left), clipped to max_steer, as the servos' targets."""
        lim = self.config.rover.max_steer
        a = np.clip(np.asarray(angles, float), -lim, lim)
        self.q_off[self.steer_idx] = a
        self.mbs.SetObjectParameter(self.tree, "jointPositionOffsetVector", self.q_off.tolist())
        return a


def _ry(angle: float) -> np.ndarray:
    """Rotation about y (Exudyn's RevoluteY joint)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
