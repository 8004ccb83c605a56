"""Schemas of the `swarm_capture`, `push` and `capture_and_push` kinds (lecture 20).

Units: metres, kilograms, newtons, seconds, radians (rad/s for wheel speeds). The arena is a
rectangle centred at the origin; the object's pose is that of its centre of gravity.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, Field, model_validator

from sim.core import polygon as geometry
from sim.core.config import (
    ControllerConfig,
    CostItem,
    FieldValueError,
    GAConfig,
    Length,
    RefineConfig,
    ScenarioBase,
    Strict,
    VerifyBase,
)
from sim.core.kind import LockStepSpec
from sim.core.shapes import ObjectShape, PolygonShape, shape_vertices

XY = tuple[float, float]
Pose = tuple[float, float, float]


class Arena(BaseModel):
    model_config = Strict
    width: Length = 10.0
    height: Length = 10.0

    def contains(self, xy: np.ndarray | XY, pad: float = 0.0) -> bool:
        """Whether a point lies inside the arena with `pad` to spare."""
        x, y = float(xy[0]), float(xy[1])
        return abs(x) <= 0.5 * self.width - pad and abs(y) <= 0.5 * self.height - pad


class StillTrajectory(BaseModel):
    model_config = Strict
    type: Literal["still"]


class LineTrajectory(BaseModel):
    model_config = Strict
    type: Literal["line"]
    velocity: XY = Field(description="m/s")


class CircleTrajectory(BaseModel):
    model_config = Strict
    type: Literal["circle"]
    center: XY
    speed: float = Field(ge=-10, le=10, description="m/s along the circle, > 0 counter-clockwise")


class WaypointTrajectory(BaseModel):
    model_config = Strict
    type: Literal["waypoints"]
    points: list[XY] = Field(min_length=1, description="visited after the start position")
    speed: float = Field(gt=0, le=10, description="m/s")
    loop: bool = True


Trajectory = Annotated[
    StillTrajectory | LineTrajectory | CircleTrajectory | WaypointTrajectory,
    Field(discriminator="type"),
]


class ObjectConfig(BaseModel):
    model_config = Strict
    shape: ObjectShape
    mass: float = Field(default=3.0, gt=0, le=1e4, description="kg")
    ground_mu: float = Field(default=0.2, ge=0, le=2, description="Coulomb friction to ground")
    start: Pose = (0.0, 0.0, 0.0)
    trajectory: Trajectory = StillTrajectory(type="still")
    drive_damping: float = Field(
        default=40.0, gt=0, le=1e5, description="N s/m, gain of the velocity tracking drive"
    )

    @cached_property
    def vertices(self) -> np.ndarray:
        """Counter-clockwise outline about the centre of gravity (object frame)."""
        v = shape_vertices(self.shape)
        return v - geometry.centroid(v)


class RobotsConfig(BaseModel):
    model_config = Strict
    min: int = Field(default=4, ge=1, le=64)
    max: int = Field(default=8, ge=1, le=64)
    radius: float = Field(default=0.1, gt=0, le=10, description="m, robot disc")
    mass: float = Field(default=2.0, gt=0, le=1e3, description="kg")
    wheel_radius: float = Field(default=0.05, gt=0, le=5, description="m")
    wheel_base: float = Field(default=0.16, gt=0, le=10, description="m between the wheels")
    max_wheel_speed: float = Field(default=10.0, gt=0, le=1e3, description="rad/s")
    max_wheel_torque: float = Field(default=0.5, gt=0, le=1e3, description="N m per wheel")
    start: list[Pose] | None = Field(default=None, description="poses; default: scattered")
    scatter_radius: tuple[float, float] = Field(
        default=(2.0, 3.5), description="m, ring about the object's start for scattered robots"
    )
    places: list[float] | None = Field(
        default=None,
        description="push: given places as boundary arc fractions in [0, 1) from vertex 0",
    )

    @model_validator(mode="after")
    def _consistent(self) -> RobotsConfig:
        if self.max < self.min:
            raise FieldValueError("max", f"must be at least robots.min ({self.min})")
        if self.wheel_base > 2 * self.radius:
            raise FieldValueError("wheel_base", "wheels must fit inside the robot disc")
        if self.start is not None and len(self.start) < self.max:
            raise FieldValueError("start", f"needs robots.max = {self.max} poses")
        lo, hi = self.scatter_radius
        if not 0 <= lo <= hi:
            raise FieldValueError(
                "scatter_radius", "must be (inner, outer) with 0 <= inner <= outer"
            )
        if self.places is not None:
            if not self.min <= len(self.places) <= self.max:
                raise FieldValueError("places", "count must lie in [robots.min, robots.max]")
            if any(not 0 <= p < 1 for p in self.places):
                raise FieldValueError("places", "arc fractions must lie in [0, 1)")
        return self

    @property
    def max_speed(self) -> float:
        return self.wheel_radius * self.max_wheel_speed


class ObstacleConfig(BaseModel):
    """A disc moving on a circle about `center` (orbit 0: standing still), or starting at
    `center` and looping through `waypoints` at `speed`."""

    model_config = Strict
    radius: Length
    center: XY
    orbit: float = Field(default=0.0, ge=0, le=100, description="m, radius of the circle")
    speed: float = Field(default=0.0, ge=-10, le=10, description="m/s, > 0 counter-clockwise")
    phase: float = Field(
        default=0.0, ge=-2 * math.pi, le=2 * math.pi, description="rad, start angle on the circle"
    )
    waypoints: list[XY] | None = Field(
        default=None, min_length=1, max_length=64, description="loop after center (m)"
    )
    mass: float = Field(default=50.0, gt=0, le=1e5, description="kg (heavy: hardly pushed)")

    @model_validator(mode="after")
    def _one_motion(self) -> ObstacleConfig:
        if self.waypoints is not None:
            if self.orbit != 0:
                raise FieldValueError("orbit", "give either an orbit or waypoints, not both")
            if self.speed == 0:
                raise FieldValueError("speed", "a waypoint loop needs a speed")
        return self

    def path(self) -> np.ndarray:
        """The closed polyline the obstacle's centre travels (one point if it stands still)."""
        c = np.asarray(self.center, float)
        if self.waypoints is not None:
            return np.vstack([c, np.asarray(self.waypoints, float), c])
        if self.orbit <= 0 or self.speed == 0:
            return c[None]
        a = np.linspace(0.0, 2 * np.pi, 65)
        return c + self.orbit * np.column_stack([np.cos(a), np.sin(a)])


class PlacementConfig(BaseModel):
    """The lecture's single-objective GA over boundary places (eq. with N^k)."""

    model_config = Strict
    k: float = Field(default=2.0, ge=0, le=10, description="penalty exponent on N")
    eps: float = Field(default=0.1, gt=0, le=10, description="balance regulariser")
    boundary_points: int = Field(default=48, ge=8, le=1024)
    clearance: float = Field(default=0.02, ge=0, le=10, description="m between robot discs")
    margin: float = Field(default=0.3, gt=0, le=10, description="m, expanded boundary offset")
    corner_clearance: float = Field(
        default=0.05, ge=0, le=10, description="m, no place this close to a vertex"
    )
    min_closure_margin: float = Field(default=0.02, ge=0, le=1)


class PlanningConfig(BaseModel):
    model_config = Strict
    projective: bool = True
    horizon_steps: int = Field(default=10, ge=1, le=200, description="control steps ahead")
    clearance: float = Field(default=0.05, ge=0, le=10, description="m between images")
    sidestep_deg: tuple[float, ...] = (30.0, 60.0, 90.0, 120.0)


class CaptureConfig(BaseModel):
    model_config = Strict
    place_tol: float = Field(default=0.1, gt=0, le=10, description="m, on the expanded boundary")
    approach_timeout: float = Field(default=20.0, gt=0, le=1e4, description="s, then close in")
    close_speed: float = Field(default=0.15, gt=0, le=10, description="m/s relative, closing in")
    contact_tol: float = Field(default=0.01, gt=0, le=1, description="m gap counted as contact")
    press: float = Field(default=0.01, ge=0, le=1, description="m, target depth of the squeeze")
    hold_s: float = Field(default=0.3, ge=0, le=100, description="s all in contact = captured")


class SimConfig(BaseModel):
    model_config = Strict
    duration: float = Field(default=40.0, gt=0, le=3600, description="s, upper bound")
    control_hz: float = Field(default=20.0, ge=1, le=1000)
    step: float = Field(default=2e-3, gt=0, le=0.05, description="s, RK44 step")
    contact_stiffness: float = Field(default=1e5, gt=0, le=1e9, description="N/m effective")
    contact_damping: float = Field(default=200.0, ge=0, le=1e6, description="N s/m effective")
    stop_when_done: bool = True
    settle_s: float = Field(default=1.0, ge=0, le=100, description="s simulated after done")


class VerifyConfig(VerifyBase):
    """How many chosen solutions the runner simulates."""

    solutions: int = Field(default=1, ge=0, le=10)


class GoalConfig(BaseModel):
    model_config = Strict
    position: XY
    tolerance: float = Field(default=0.1, gt=0, le=10, description="m")
    heading: float | None = Field(
        default=None, ge=-2 * math.pi, le=2 * math.pi, description="rad, the object's final heading"
    )
    heading_tol: float = Field(default=0.15, gt=0, le=3.2, description="rad")


class PushConfig(BaseModel):
    model_config = Strict
    decision_s: float = Field(default=0.5, gt=0, le=100, description="s between active-set GAs")
    population: int = Field(default=16, ge=4, le=1000)
    generations: int = Field(default=8, ge=1, le=1000)
    push_speed: float = Field(default=0.2, gt=0, le=10, description="m/s of an active robot")
    passive_gap: float = Field(default=0.04, ge=0, le=10, description="m kept by passive robots")
    min_gain: float = Field(default=0.5, ge=0, le=64, description="least D . sum F to push")
    moment_tol: float = Field(default=0.3, ge=0, le=64, description="|sum M| / size allowed")
    turn_moment: float = Field(
        default=0.1, ge=0, le=64, description="least sum M / size that turns to goal.heading"
    )


class SwarmController(ControllerConfig):
    agent: str = Field(
        default="swarm", pattern=r"^[A-Za-z0-9_-]{1,64}$", description="agent name in the keys"
    )


class SwarmBase(ScenarioBase):
    """Fields shared by the swarm kinds."""

    arena: Arena = Arena()
    object: ObjectConfig
    robots: RobotsConfig = RobotsConfig()
    obstacles: list[ObstacleConfig] = Field(default_factory=list, max_length=32)
    placement: PlacementConfig = PlacementConfig()
    planning: PlanningConfig = PlanningConfig()
    capture: CaptureConfig = CaptureConfig()
    sim: SimConfig = SimConfig()
    ga: GAConfig = GAConfig(population=60, generations=60)
    refine: RefineConfig = RefineConfig(solutions=0)
    verify: VerifyConfig = VerifyConfig()
    controller: SwarmController = SwarmController()

    @model_validator(mode="after")
    def _swarm_consistent(self) -> SwarmBase:
        v = self.object.vertices
        problem = geometry.polygon_problem(v)
        if problem:
            field = (
                "object.shape.vertices"
                if isinstance(self.object.shape, PolygonShape)
                else ("object.shape")
            )
            raise FieldValueError(field, f"polygon {problem}")
        r = self.robots.radius
        loop = geometry.perimeter(v) + 2 * np.pi * r  # locus of touching robot centres
        need = self.robots.min * (2 * r + self.placement.clearance)
        if need > loop:
            raise FieldValueError(
                "robots.min",
                f"{self.robots.min} robots of radius {r:g} m do not fit around the object "
                f"(they need {need:.3g} m of a {loop:.3g} m contact loop)",
            )
        if self.robots.max < 4 and self.kind != "push":
            raise FieldValueError("robots.max", "planar form closure needs at least 4 robots")
        from sim.kinds.swarm.placement import most_that_fit  # here: it needs this module's models

        most = most_that_fit(v, self.placement, r)
        if most < self.robots.min:
            raise FieldValueError(
                "robots.min",
                f"at most {most} robots of radius {r:g} m fit on the object's usable boundary "
                f"places ({2 * r + self.placement.clearance:g} m apart)",
            )
        if self.placement.boundary_points < self.robots.max:
            raise FieldValueError("placement.boundary_points", "fewer places than robots.max")
        if not self.arena.contains(self.object.start[:2], self.circumradius):
            raise FieldValueError("object.start", "the object does not fit in the arena there")
        for i, ob in enumerate(self.obstacles):
            if not all(self.arena.contains(q, ob.radius) for q in ob.path()):
                raise FieldValueError(
                    f"obstacles.{i}.center", "its path (orbit or waypoints) leaves the arena"
                )
        if self.robots.start is not None:
            for i, p in enumerate(self.robots.start):
                if not self.arena.contains(p[:2], r):
                    raise FieldValueError(f"robots.start.{i}", "outside the arena")
        if self.sim.step > 0.5 / self.sim.control_hz:
            raise FieldValueError("sim.step", "must be at most half a control period")
        return self

    @property
    def circumradius(self) -> float:
        return float(np.max(np.linalg.norm(self.object.vertices, axis=1)))

    def cost(self) -> list[CostItem]:
        """Besides the GA: the integration and control steps of one simulation, and how long
        a lock-step run may wait for its agent."""
        items = super().cost()
        items.append(
            CostItem(
                "sim_steps",
                self.sim.duration / self.sim.step,
                "sim.duration / sim.step integration steps",
            )
        )
        items.append(
            CostItem(
                "control_steps",
                self.sim.duration * self.sim.control_hz,
                "sim.duration x sim.control_hz control steps",
            )
        )
        if self.controller.kind == "zenoh":
            wait = max(self.controller.wait_s, self.controller.timeout_s)
            items.append(
                CostItem("lockstep_wait_s", wait, "max(controller.wait_s, controller.timeout_s)")
            )
        return items

    def lockstep(self) -> LockStepSpec | None:
        """With `controller.kind: zenoh`, one agent answers every control step with the wheel
        speeds of every robot (schemas in `sim.kinds.swarm.lockstep`)."""
        ctl = self.controller
        if ctl.kind != "zenoh":
            return None
        from sim.kinds.swarm import lockstep

        return LockStepSpec(
            agent=ctl.agent,
            timeout_s=ctl.timeout_s,
            on_timeout=ctl.on_timeout,
            wait_s=ctl.wait_s,
            observation_schema=lockstep.OBSERVATION,
            action_schema=lockstep.ACTION,
        )


class SwarmCaptureConfig(SwarmBase):
    """Capture a moving object with N differential-drive robots (form closure, lecture 20)."""

    kind: Literal["swarm_capture"]


class _GoalMixin(SwarmBase):
    goal: GoalConfig
    push: PushConfig = PushConfig()

    @model_validator(mode="after")
    def _goal_reachable(self) -> _GoalMixin:
        pad = self.circumradius + 2 * self.robots.radius
        if not self.arena.contains(self.goal.position, pad):
            raise FieldValueError(
                "goal.position",
                f"unreachable: the object and its robots ({pad:.3g} m about the goal) do not "
                f"fit in the {self.arena.width:g} x {self.arena.height:g} m arena there",
            )
        goal = np.asarray(self.goal.position, float)
        for i, ob in enumerate(self.obstacles):
            path = ob.path()
            if len(path) == 1 and np.linalg.norm(goal - path[0]) < ob.radius + pad:
                raise FieldValueError(
                    "goal.position",
                    f"unreachable: standing obstacle {i} (at {list(ob.center)}, radius "
                    f"{ob.radius:g} m) leaves no room for the object and its robots there",
                )
        return self


class PushKindConfig(_GoalMixin):
    """Push a captured object to a goal, choosing active robots by a GA each interval."""

    kind: Literal["push"]


class CaptureAndPushConfig(_GoalMixin):
    """Capture the moving object, then push it to the goal."""

    kind: Literal["capture_and_push"]
