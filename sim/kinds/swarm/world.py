"""The Exudyn model of the arena: robots, object and obstacles as planar rigid bodies.

Model
-----
* Every body is a ``NodeRigidBody2D`` + ``ObjectRigidBody2D`` (x, y, theta); no gravity, the
  plane is horizontal. Bodies touch only through one ``GeneralContact``: robots and obstacles
  are spheres in the plane z = 0, the object is the side walls of its polygon extruded to a
  prism (two triangles per edge). Linear penalty contact, frictionless (the lecture's unit
  normal forces), stiffness combined in series and damping in parallel by Exudyn, so each side
  gets 2 k and d / 2 for an effective k and d.
* Robots are driven as described in `diffdrive`: ``CoordinateSpringDamperExt`` dampers to
  ground on x, y, theta whose ``velocityOffset`` is the commanded body velocity, set once per
  control step.
* The object follows its prescribed trajectory through the same kind of velocity-tracking
  drive (gain ``object.drive_damping``, velocity offsets with a position correction and a
  friction feed-forward, per control step) until it is captured; then the drive is switched
  off. Ground friction is Coulomb friction of the Ext dampers (``dynamicFrictionForce``,
  regularised below ``frictionProportionalZone``) on x and y separately (a box-shaped friction
  limit instead of a disc) and on theta with a torque mu m g times the mean lever of the area.
* Obstacles are heavy discs driven the same way along their circles.

Stepping: ``mbs.SolveDynamic`` with RK44 over the whole run, and a pre-step user function that
does nothing but compare the time except at control instants, where it reads the state, calls
the supervisor and sets the new velocity offsets. So the only per-step Python is a float
comparison (about a microsecond).

Exudyn traps (1.13.6): the pre-step function gets the END time of the coming step, and the
state it sees is that at the start of the step; node output ``Coordinates`` of a 2D rigid body
are displacements from the reference coordinates (``Position`` is absolute); returning False
from the pre-step function stops the solver cleanly; ``CoordinateSpringDamperExt`` tracks
``velocityOffset`` in the sense of the coordinate (force d (v_offset - v) on the body).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import exudyn as exu
import exudyn.itemInterface as eii
import numpy as np

from sim.core.exudyn_contact import add_polygon_walls
from sim.core.exudyn_solve import solve_dynamic
from sim.core.polygon import area_and_polar_moment
from sim.kinds.swarm.config import ObjectConfig, SimConfig
from sim.kinds.swarm.diffdrive import DiffDrive
from sim.kinds.swarm.motion import PathMotion

G = 9.81
#: explicit-step stability: keep h * (friction slope / mass) below this
FRICTION_STABILITY = 0.5
#: time constant of the obstacles' velocity tracking, s
OBSTACLE_TAU = 0.05


@dataclass(frozen=True)
class Obstacle:
    radius: float
    mass: float
    motion: PathMotion


@dataclass
class WorldState:
    """Poses and velocities (x, y, theta) at time t."""

    t: float
    robots: np.ndarray  # (N, 3)
    robots_v: np.ndarray  # (N, 3)
    object: np.ndarray  # (3,)
    object_v: np.ndarray  # (3,)
    obstacles: np.ndarray  # (M, 2)
    obstacles_v: np.ndarray  # (M, 2)


def polygon_mass_props(v: np.ndarray, mass: float) -> tuple[float, float]:
    """Inertia about the centroid (v is centred) and the mean distance of the area from it."""
    area, j = area_and_polar_moment(v)
    w = np.roll(v, -1, axis=0)
    c = v[:, 0] * w[:, 1] - w[:, 0] * v[:, 1]
    # mean |r| by a fan of triangles from the centroid, 64 radial samples each
    s = (np.arange(64) + 0.5) / 64
    mean_r = 0.0
    for a, b, ci in zip(v, w, c, strict=True):
        pts = np.sqrt(s)[:, None, None] * (a[None, None] + s[None, :, None] * (b - a)[None, None])
        mean_r += 0.5 * ci * float(np.mean(np.linalg.norm(pts, axis=-1)))
    return mass * j / area, mean_r / area


class World:
    """Builds the model; `run` integrates it, calling `on_control(state)` every control step."""

    def __init__(
        self,
        vertices: np.ndarray,
        obj: ObjectConfig,
        object_motion: PathMotion,
        drive: DiffDrive,
        robot_starts: np.ndarray,
        obstacles: list[Obstacle],
        sim: SimConfig,
        extent: float,
    ):
        self.vertices = vertices
        self.drive = drive
        self.sim = sim
        self.obj_cfg = obj
        self.object_motion = object_motion
        self.obstacles = obstacles
        self.n = len(robot_starts)
        self.h = sim.step
        self.dt = 1.0 / sim.control_hz
        self.object_driven = object_motion.kind != "still"

        sc = exu.SystemContainer()
        self._sc = sc
        mbs = sc.AddSystem()
        self.mbs = mbs
        mbs.AddObject(eii.ObjectGround())
        g_node = mbs.AddNode(eii.NodePointGround())
        self._mg = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=g_node, coordinate=0))

        gc = mbs.AddGeneralContact()
        gc.verboseMode = 0
        gc.SetFrictionPairings(np.array([[0.0]]))
        r = drive.radius
        h_z = 2.0 * r
        gc.SetSearchTreeBox(pMin=[-extent, -extent, -2 * h_z], pMax=[extent, extent, 2 * h_z])
        cells = max(2, min(16, int(extent / (4 * r))))
        gc.SetSearchTreeCellSize(numberOfCells=[cells, cells, 1])
        k_side = 2.0 * sim.contact_stiffness
        d_side = 0.5 * sim.contact_damping

        self._ref: list[np.ndarray] = []
        self._nodes: list[int] = []

        # robots
        self.robot_dampers: list[tuple[int, int, int]] = []
        for pose in robot_starts:
            node = self._body(pose, drive.mass, drive.inertia)
            mk = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=node))
            gc.AddSphereWithMarker(
                mk,
                radius=r,
                contactStiffness=k_side,
                contactDamping=d_side,
                frictionMaterialIndex=0,
            )
            c = (drive.c_lin, drive.c_lin, drive.c_rot)
            self.robot_dampers.append(tuple(self._damper(node, i, damping=c[i]) for i in range(3)))

        # object
        self.obj_mass = obj.mass
        inertia, mean_r = polygon_mass_props(vertices, obj.mass)
        self.obj_inertia = inertia
        node = self._body(np.asarray(obj.start, float), obj.mass, inertia)
        self.obj_node_index = len(self._nodes) - 1
        mk = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=node))
        add_polygon_walls(gc, mk, vertices, h_z, k_side, d_side)
        self.friction_force = obj.ground_mu * obj.mass * G
        if self.friction_force > 0:
            f_rot = self.friction_force * mean_r
            for i, (f, m) in enumerate(
                ((self.friction_force, obj.mass),) * 2 + ((f_rot, inertia),)
            ):
                zone = max(1e-2, f * self.h / (m * FRICTION_STABILITY))
                self._damper(node, i, friction=f, zone=zone)
        c_obj = obj.drive_damping
        c_rot = c_obj * inertia / obj.mass
        self.obj_drive = tuple(
            self._damper(node, i, damping=(c_obj, c_obj, c_rot)[i]) for i in range(3)
        )
        self.obj_drive_active = True
        if not self.object_driven:
            self.release_object()

        # obstacles
        self.obs_dampers: list[tuple[int, int]] = []
        for ob in obstacles:
            p0, _ = ob.motion.state(0.0)
            node = self._body(np.array([p0[0], p0[1], 0.0]), ob.mass, 0.5 * ob.mass * ob.radius**2)
            mk = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=node))
            gc.AddSphereWithMarker(
                mk,
                radius=ob.radius,
                contactStiffness=k_side,
                contactDamping=d_side,
                frictionMaterialIndex=0,
            )
            c = ob.mass / OBSTACLE_TAU
            self.obs_dampers.append(
                (self._damper(node, 0, damping=c), self._damper(node, 1, damping=c))
            )
            self._damper(node, 2, damping=0.5 * ob.mass * ob.radius**2 / OBSTACLE_TAU)

        mbs.Assemble()
        self._idx = np.array([mbs.GetNodeODE2Index(n) for n in self._nodes])
        self._ref_arr = np.array(self._ref)
        self.commands = np.zeros((self.n, 2))

    # -- model building ------------------------------------------------------------------
    def _body(self, pose: np.ndarray, mass: float, inertia: float) -> int:
        node = self.mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[float(p) for p in pose]))
        self.mbs.AddObject(eii.ObjectRigidBody2D(nodeNumber=node, mass=mass, inertia=inertia))
        self._nodes.append(node)
        self._ref.append(np.asarray(pose, float))
        return node

    def _damper(
        self,
        node: int,
        coord: int,
        *,
        damping: float = 0.0,
        friction: float = 0.0,
        zone: float = 0.0,
    ) -> int:
        mc = self.mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=node, coordinate=coord))
        return self.mbs.AddObject(
            eii.ObjectConnectorCoordinateSpringDamperExt(
                markerNumbers=[self._mg, mc],
                damping=damping,
                velocityOffset=0.0,
                dynamicFrictionForce=friction,
                frictionProportionalZone=zone,
            )
        )

    # -- state and actuation -------------------------------------------------------------
    def read(self, t: float) -> WorldState:
        """All poses and velocities at once (two vector reads)."""
        sd = self.mbs.systemData
        q = np.asarray(sd.GetODE2Coordinates())
        v = np.asarray(sd.GetODE2Coordinates_t())
        idx = self._idx[:, None] + np.arange(3)
        pose = q[idx] + self._ref_arr
        vel = v[idx]
        n, k = self.n, self.obj_node_index
        return WorldState(
            t=t,
            robots=pose[:n].copy(),
            robots_v=vel[:n].copy(),
            object=pose[k].copy(),
            object_v=vel[k].copy(),
            obstacles=pose[k + 1 :, :2].copy(),
            obstacles_v=vel[k + 1 :, :2].copy(),
        )

    def set_wheels(self, i: int, w1: float, w2: float, theta: float) -> None:
        """Command robot i: wheel speeds, limited, written as body velocity offsets."""
        lim = self.drive.max_wheel_speed
        w1, w2 = min(max(w1, -lim), lim), min(max(w2, -lim), lim)
        self.commands[i] = (w1, w2)
        v, yaw = self.drive.body_speeds(w1, w2)
        dx, dy, dth = self.robot_dampers[i]
        # the world-frame offsets hold for a control period while the robot turns: aim them
        # along the heading at mid-period, which halves the sideways slip of the wheels
        mid = theta + 0.5 * yaw * self.dt
        self.mbs.SetObjectParameter(dx, "velocityOffset", v * math.cos(mid))
        self.mbs.SetObjectParameter(dy, "velocityOffset", v * math.sin(mid))
        self.mbs.SetObjectParameter(dth, "velocityOffset", yaw)

    def drive_object(self, t: float, pose: np.ndarray, kp: float = 2.0) -> None:
        """Velocity offsets that keep the object on its trajectory (until released)."""
        if not self.obj_drive_active:
            return
        p_ref, v_ref = self.object_motion.state(t)
        v = v_ref + kp * (p_ref - pose[:2])
        speed = float(np.hypot(*v))
        if speed > 1e-9:  # friction feed-forward along the motion
            v = v + v / speed * self.friction_force / self.obj_cfg.drive_damping
        th_ref = float(self.obj_cfg.start[2])
        dx, dy, dth = self.obj_drive
        self.mbs.SetObjectParameter(dx, "velocityOffset", float(v[0]))
        self.mbs.SetObjectParameter(dy, "velocityOffset", float(v[1]))
        self.mbs.SetObjectParameter(dth, "velocityOffset", kp * (th_ref - float(pose[2])))

    def release_object(self) -> None:
        """Switch the object's own drive off (captured: only friction and robots act)."""
        for d in self.obj_drive:
            self.mbs.SetObjectParameter(d, "activeConnector", False)
        self.obj_drive_active = False

    def drive_obstacles(self, t: float, positions: np.ndarray, kp: float = 5.0) -> None:
        for j, ob in enumerate(self.obstacles):
            p_ref, v_ref = ob.motion.state(t)
            v = v_ref + kp * (p_ref - positions[j])
            dx, dy = self.obs_dampers[j]
            self.mbs.SetObjectParameter(dx, "velocityOffset", float(v[0]))
            self.mbs.SetObjectParameter(dy, "velocityOffset", float(v[1]))

    # -- integration -----------------------------------------------------------------------
    def run(
        self,
        duration: float,
        on_control: Callable[[WorldState], bool],
        on_sample: Callable[[WorldState], None] | None = None,
        sample_every: int = 5,
    ) -> bool:
        """Integrate up to `duration`; `on_control` runs at t = 0, dt, 2 dt, ... and returns
        False to stop; `on_sample` sees the state every `sample_every` integration steps in
        between (measurements that the control rate would sample too coarsely). Returns the
        solver's success flag."""
        h, dt = self.h, self.dt
        step = [0]
        nxt = [0.0]
        k = [0]

        def pre_step(mbs_, t_end: float) -> bool:
            t = t_end - h  # the state seen here is at the start of the step
            step[0] += 1
            if t < nxt[0] - 0.5 * h:
                if on_sample is not None and step[0] % sample_every == 0:
                    on_sample(self.read(t))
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
        ss.show.computationTime = False
        ss.parallel.numberOfThreads = 1
        # exceptions of on_control/on_sample and Ctrl-C are raised after the solver stopped
        return solve_dynamic(self.mbs, ss, exu.DynamicSolverType.RK44, pre_step)
