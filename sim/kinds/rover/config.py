"""Schema of the `rover` kind: a 6-wheel rover on 3D terrain (lecture 20, Raja et al. 2015).

Units: metres, kilograms, newtons, seconds, radians (rad/s for wheel speeds). The terrain spans
x in [0, size_x], y in [0, size_y]; heights z are up. A heightmap file is read relative to the
scenario's folder, which `sim.scenario.load_scenario` passes in the validation context as
`scenario_dir`; text parsed without a folder (remote input) may not name files.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from sim.core.config import (
    ControllerConfig,
    CostItem,
    FieldValueError,
    GAConfig,
    RefineConfig,
    ScenarioBase,
    VerifyBase,
)
from sim.core.heightmap import MAX_GRID, HeightmapFile, read_heightmap
from sim.core.kind import LockStepSpec

Strict = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
Length = Annotated[float, Field(gt=0, le=1000, description="m")]
XY = tuple[float, float]
#: largest (rate x step) of the model's fastest parts that explicit Euler takes (see
#: RoverConfig._check_step); 1e-3 s with the defaults is at 0.34
STABLE = 0.6
#: objective names, in the lecture's order
OBJECTIVE_NAMES = ("f1", "f2", "f3", "f4")


def _ordered(v: XY, field: str) -> XY:
    if v[0] > v[1]:
        raise FieldValueError(field, f"lower {v[0]:g} is above upper {v[1]:g}")
    return v


class RandomFeatures(BaseModel):
    """Seeded random hills or craters placed uniformly on the terrain."""

    model_config = Strict
    count: int = Field(default=0, ge=0, le=256)
    size: XY = Field(default=(0.5, 2.0), description="m, range of hill heights or crater depths")
    radius: XY = Field(default=(2.0, 6.0), description="m, range of radii")

    @model_validator(mode="after")
    def _ranges(self) -> RandomFeatures:
        _ordered(self.size, "size")
        _ordered(self.radius, "radius")
        if self.size[0] < 0:
            raise FieldValueError("size", "must not be negative")
        if self.radius[0] <= 0:
            raise FieldValueError("radius", "must be positive")
        return self


class Feature(BaseModel):
    """One placed feature: a hill of `size` m height or a crater of `size` m depth (with a rim
    of `rim` times the depth) of radius `radius`."""

    model_config = Strict
    type: Literal["hill", "crater"]
    center: XY = Field(description="m")
    radius: Length
    size: float = Field(ge=0, le=1000, description="m, hill height or crater depth")
    rim: float = Field(default=0.25, ge=0, le=2, description="crater rim height / depth")


class Ramp(BaseModel):
    """A smooth rise of `height` m from `start` to `end`, `width` m wide, level beyond `end`."""

    model_config = Strict
    start: XY = Field(description="m")
    end: XY = Field(description="m")
    width: Length
    height: float = Field(ge=-1000, le=1000, description="m, rise from start to end")

    @model_validator(mode="after")
    def _long(self) -> Ramp:
        if math.dist(self.start, self.end) < 1e-6:
            raise FieldValueError("end", "must differ from start")
        return self


class Roughness(BaseModel):
    """Fine random relief: smoothed white noise of `amplitude` m rms over `wavelength` m."""

    model_config = Strict
    amplitude: float = Field(default=0.0, ge=0, le=100, description="m rms")
    wavelength: float = Field(default=1.0, gt=0, le=1000, description="m")


class TerrainConfig(BaseModel):
    model_config = Strict
    size: XY | None = Field(
        default=None, description="m, x and y extent; from the heightmap's shape with a file"
    )
    resolution: float = Field(gt=0, le=100, description="m between heightmap samples")
    heightmap: HeightmapFile | None = None
    hills: RandomFeatures = RandomFeatures()
    craters: RandomFeatures = RandomFeatures()
    features: list[Feature] = Field(default_factory=list, max_length=256)
    ramps: list[Ramp] = Field(default_factory=list, max_length=64)
    roughness: Roughness = Roughness()
    footprint: float | None = Field(
        default=None,
        gt=0,
        le=100,
        description="m, smoothing length of slope and roughness maps; default the rover's length",
    )

    @field_validator("size")
    @classmethod
    def _positive_size(cls, v: XY | None) -> XY | None:
        if v is not None and min(v) <= 0:
            raise ValueError("both extents must be positive")
        return v


class Rock(BaseModel):
    model_config = Strict
    center: XY = Field(description="m")
    radius: float = Field(gt=0, le=100, description="m")


class RandomRocks(BaseModel):
    model_config = Strict
    count: int = Field(default=0, ge=0, le=512)
    radius: XY = Field(default=(0.3, 0.8), description="m, range of radii")

    @model_validator(mode="after")
    def _ranges(self) -> RandomRocks:
        _ordered(self.radius, "radius")
        if self.radius[0] <= 0:
            raise FieldValueError("radius", "must be positive")
        return self


class RocksConfig(BaseModel):
    """Rocks are the obstacles: the planner keeps away from them, and they stand on the terrain
    as caps of `height_ratio` times their radius (so the Exudyn rover meets them too)."""

    model_config = Strict
    fixed: list[Rock] = Field(default_factory=list, max_length=512)
    random: RandomRocks = RandomRocks()
    height_ratio: float = Field(default=0.6, ge=0, le=5, description="cap height / radius")


class MotorConfig(BaseModel):
    """Motor data of the lecture's f3 (copper loss M_R I^2 with I = g_m r T / K_t)."""

    model_config = Strict
    resistance: float = Field(default=0.5, gt=0, le=1e3, description="ohm, M_R")
    torque_constant: float = Field(default=0.03, gt=0, le=100, description="N m/A, K_t")
    gear_ratio: float = Field(
        default=1 / 60,
        gt=0,
        le=1,
        description="g_m: motor torque per wheel torque (1/60 for a 60:1 gearbox)",
    )


class SuspensionConfig(BaseModel):
    """Each wheel on a sprung vertical leg; with `kind: rocker_bogie` the legs hang from a
    rocker per side (front wheel on it, a bogie with the middle and rear wheels at its rear
    end), the two rockers joined by a differential bar (the chassis pitches by their mean).
    `rover.suspension: rocker_bogie` alone is short for `{kind: rocker_bogie}`."""

    model_config = Strict
    kind: Literal["rigid", "rocker_bogie"] = Field(
        default="rigid",
        description="rigid (legs on the chassis) or rocker_bogie (legs on rockers and bogies)",
    )
    stiffness: float = Field(default=1500.0, gt=0, le=1e7, description="N/m per wheel")
    damping: float = Field(default=150.0, ge=0, le=1e6, description="N s/m per wheel")
    differential_stiffness: float = Field(
        default=2e4,
        gt=0,
        le=1e7,
        description="N m/rad, the differential bar holding the rockers at opposite angles",
    )

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, v: object) -> object:
        return {"kind": v} if isinstance(v, str) else v


class RoverSpec(BaseModel):
    """Six wheels in three axles (front, middle, rear), wheel i = 1..6 numbered left, right
    per axle from the front (so 1, 3, 5 are left), each on its own sprung vertical leg."""

    model_config = Strict
    mass: float = Field(default=30.0, gt=0, le=1e4, description="kg, chassis")
    wheel_mass: float = Field(default=1.0, gt=0, le=1e3, description="kg per wheel")
    wheel_radius: float = Field(default=0.15, gt=0, le=5, description="m")
    wheel_inertia: float = Field(
        default=0.06, gt=0, le=1e3, description="kg m^2 about the axle, gearbox and rotor included"
    )
    axles: tuple[float, float, float] = Field(
        default=(0.5, 0.0, -0.5), description="m, x of front, middle, rear axle (body frame)"
    )
    track: float = Field(default=0.8, gt=0, le=20, description="m between left and right wheels")
    chassis_size: tuple[float, float, float] = Field(
        default=(1.2, 0.6, 0.2), description="m, box of the chassis (inertia and pictures)"
    )
    hub_depth: float = Field(
        default=0.25, gt=0, le=10, description="m, wheel hubs below the chassis centre at rest"
    )
    suspension: SuspensionConfig = SuspensionConfig()
    motor: MotorConfig = MotorConfig()
    max_wheel_speed: float = Field(default=13.0, gt=0, le=1e3, description="rad/s")
    max_wheel_torque: float = Field(default=18.0, gt=0, le=1e5, description="N m per wheel")
    friction: float = Field(default=0.8, gt=0, le=3, description="wheel-ground Coulomb coefficient")
    rolling_resistance: float = Field(default=0.01, ge=0, le=1, description="C_rr")
    speed: float = Field(default=1.0, gt=0, le=20, description="m/s, cruise speed")
    max_slope: float = Field(default=0.35, gt=0, lt=1.5, description="rad, steepest tilt allowed")
    clearance: float = Field(
        default=0.3, ge=0, le=100, description="m kept between the rover's outline and a rock"
    )
    turn_length: float = Field(
        default=1.0,
        gt=0,
        le=100,
        description="m of path over which a change of heading counts as the rover's turn "
        "(a follower rounds corners over about this length); with yaw_model: path",
    )
    steering: Literal["skid", "corner"] = Field(
        default="skid",
        description="skid (the sides' wheel speeds differ to turn) or corner (the four corner "
        "wheels steer about vertical axes, Ackermann-like, about a centre on the middle axle)",
    )
    max_steer: float = Field(
        default=1.0, gt=0, le=1.5, description="rad, largest corner-wheel steering angle"
    )
    yaw_model: Literal["follower", "path"] = Field(
        default="follower",
        description="how the model drives a candidate path: follower (a kinematic rollout of "
        "the built-in follower: its track, yaw rate and speed) or path (the path itself, "
        "its curvature over turn_length, at cruise speed)",
    )

    @model_validator(mode="after")
    def _geometry(self) -> RoverSpec:
        f, m, r = self.axles
        if not f > m > r:
            raise FieldValueError("axles", "must be ordered front > middle > rear")
        if self.hub_depth <= self.wheel_radius:
            raise FieldValueError("hub_depth", "must exceed the wheel radius (chassis clear)")
        return self

    @property
    def wheelbase(self) -> float:
        return self.axles[0] - self.axles[2]

    @property
    def footprint_radius(self) -> float:
        """m, radius about the centre that holds every wheel."""
        x = max(abs(a) for a in self.axles)
        return math.hypot(x, 0.5 * self.track) + self.wheel_radius

    @property
    def rocker_pivots(self) -> tuple[float, float]:
        """m, x of the rocker pivot and of the bogie pivot (body frame): the bogie's halfway
        between the middle and rear axles, the rocker's where a level rover's wheels carry
        equal loads (the front wheel's load against the bogie's two at their arms)."""
        f, m, r = self.axles
        bogie = 0.5 * (m + r)
        return (f + 2.0 * bogie) / 3.0, bogie

    @property
    def wheel_xy(self) -> np.ndarray:
        """(6, 2) wheel positions in the body frame, numbered as the lecture's A1..A6."""
        b = 0.5 * self.track
        return np.array([[x, s * b] for x in self.axles for s in (1.0, -1.0)])


class PlannerConfig(BaseModel):
    """The lecture's potential field: F = w1 F_att + w2 F_rep + w3 F_tan + w4 F_grad, followed
    in fixed steps along its direction until the goal, a stall, a rock or the step budget."""

    model_config = Strict
    step: float = Field(default=0.25, gt=0, le=100, description="m per integration step")
    attraction: Literal["conic", "parabolic"] = Field(
        default="conic", description="U_att = zeta d (conic, c = 1) or zeta d^2 / 2 (c = 2)"
    )
    zeta: float = Field(default=1.0, gt=0, le=1e6, description="attractive gain")
    eta: float = Field(default=1.0, gt=0, le=1e6, description="repulsive gain, m^3")
    q_star: float = Field(default=3.0, gt=0, le=1000, description="m, reach of the repulsion")
    goal_tol: float = Field(default=0.5, gt=0, le=100, description="m, arrived within this")
    max_length: float = Field(
        default=3.0, gt=1, le=100, description="step budget, in straight-line distances"
    )
    stall_window: int = Field(default=24, ge=2, le=10000, description="steps")
    stall_progress: float = Field(
        default=0.25, gt=0, lt=1, description="least net advance over a window, share of its steps"
    )


class WeightBounds(BaseModel):
    """Bounds of w = (w1, w2, w3, w4): attractive, repulsive, tangential, gradient."""

    model_config = Strict
    lower: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    upper: tuple[float, float, float, float] = (10.0, 10.0, 10.0, 10.0)

    @model_validator(mode="after")
    def _ordered(self) -> WeightBounds:
        for i, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True)):
            if lo < 0:
                raise FieldValueError(f"lower.{i}", "weights must not be negative")
            if hi <= lo:
                raise FieldValueError(f"upper.{i}", f"must be above lower[{i}] = {lo:g}")
        if self.upper[0] <= 0:
            raise FieldValueError("upper.0", "w1 must be able to pull towards the goal")
        return self


class RoverRefineConfig(RefineConfig):
    """IPOPT moves the GA's path sideways (knot offsets), the terrain a B-spline interpolant."""

    solutions: int = Field(default=1, ge=0, le=50, description="GA solutions refined")
    waypoint_spacing: float = Field(
        default=1.0, gt=0, le=100, description="m between the knots of the sideways offset"
    )
    max_iter: int = Field(default=60, ge=1, le=5000, description="IPOPT iterations")
    grid: float | None = Field(
        default=None,
        gt=0,
        le=100,
        description="m, spacing of the interpolant's grid; default the terrain's (<= 160 a side)",
    )


class SimConfig(BaseModel):
    """Exudyn run: explicit Euler on a KinematicTree, wheels as spheres on the terrain mesh."""

    model_config = Strict
    step: float = Field(default=1e-3, gt=0, le=0.01, description="s, integration step")
    control_hz: float = Field(default=20.0, gt=0, le=1000, description="Hz")
    mesh: float | None = Field(
        default=None, gt=0, le=100, description="m between mesh vertices; default the terrain's"
    )
    contact_stiffness: float = Field(default=1e5, gt=0, le=1e9, description="N/m, effective")
    contact_damping: float = Field(default=400.0, ge=0, le=1e7, description="N s/m, effective")
    friction_zone: float = Field(
        default=0.1, gt=0, le=10, description="m/s of slip over which friction is regularised"
    )
    lookahead: float = Field(default=1.2, gt=0, le=100, description="m, path follower")
    goal_tol: float = Field(default=0.5, gt=0, le=100, description="m, stop within this")
    timeout: float = Field(
        default=2.0, gt=1, le=100, description="sim time budget, in path lengths at cruise speed"
    )


class DriveConfig(VerifyBase):
    """How many chosen solutions are driven in Exudyn."""

    solutions: int = Field(
        default=1, ge=0, le=10, description="chosen solutions driven in Exudyn (refined first)"
    )
    max_time: float | None = Field(
        default=None,
        gt=0,
        le=3600,
        description="s of driving at most (default: until the goal, or sim.timeout)",
    )


class RoverController(ControllerConfig):
    agent: str = Field(
        default="rover", pattern=r"^[A-Za-z0-9_-]{1,64}$", description="agent name in the keys"
    )


class RoverConfig(ScenarioBase):
    """A 6-wheel rover crossing 3D terrain: GA-tuned potential field, CasADi path refinement,
    Exudyn run (lecture 20, "Potential Fields for Rovers on 3D terrain")."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    kind: Literal["rover"]
    terrain: TerrainConfig
    rocks: RocksConfig = RocksConfig()
    start: XY = Field(description="m")
    goal: XY = Field(description="m")
    rover: RoverSpec = RoverSpec()
    planner: PlannerConfig = PlannerConfig()
    weights: WeightBounds = WeightBounds()
    objectives: list[Literal["f1", "f2", "f3", "f4"]] = Field(
        default=["f1", "f2", "f3", "f4"],
        min_length=1,
        max_length=4,
        description="objectives of the main GA (NSGA-II with several)",
    )
    ga: GAConfig = GAConfig(population=40, generations=30, single_objective=True)
    refine: RoverRefineConfig = RoverRefineConfig()
    sim: SimConfig = SimConfig()
    verify: DriveConfig = DriveConfig()
    controller: RoverController = RoverController()

    _heightmap: np.ndarray | None = PrivateAttr(default=None)
    _scenario_dir: Path | None = PrivateAttr(default=None)

    @field_validator("objectives")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("objectives must not repeat")
        return v

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> RoverConfig:
        context = info.context or {}
        folder = context.get("scenario_dir")
        self._scenario_dir = Path(folder) if folder is not None else None
        t = self.terrain
        if t.heightmap is not None:
            if t.size is not None:
                raise FieldValueError(
                    "terrain.size", "follows from the heightmap's shape x resolution; leave it out"
                )
            self._heightmap = read_heightmap(t.heightmap, self._scenario_dir)
        elif t.size is None:
            raise FieldValueError("terrain.size", "needed without a heightmap file")
        sx, sy = self.extent
        n = (round(sx / t.resolution) + 1, round(sy / t.resolution) + 1)
        if min(n) < 8:
            raise FieldValueError("terrain.resolution", f"gives a {n[0]} x {n[1]} grid (< 8)")
        if max(n) > MAX_GRID:
            raise FieldValueError(
                "terrain.resolution", f"gives a {n[0]} x {n[1]} grid (largest side {MAX_GRID})"
            )
        pad = self.rover.footprint_radius
        for name in ("start", "goal"):
            x, y = getattr(self, name)
            if not (pad <= x <= sx - pad and pad <= y <= sy - pad):
                raise FieldValueError(
                    name,
                    f"({x:g}, {y:g}) is outside the terrain [0, {sx:g}] x [0, {sy:g}] m "
                    f"less the rover's reach of {pad:.2f} m",
                )
            for i, rock in enumerate(self.rocks.fixed):
                gap = math.dist((x, y), rock.center) - rock.radius
                if gap < pad:
                    raise FieldValueError(
                        name,
                        f"({x:g}, {y:g}) is inside rock rocks.fixed[{i}] or within the rover's "
                        f"reach of {pad:.2f} m of it",
                    )
        if math.dist(self.start, self.goal) <= self.planner.goal_tol:
            raise FieldValueError("goal", "is within planner.goal_tol of the start")
        for i, rock in enumerate(self.rocks.fixed):
            cx, cy = rock.center
            if not (0 <= cx <= sx and 0 <= cy <= sy):
                raise FieldValueError(f"rocks.fixed.{i}.center", "outside the terrain")
        self._check_step()
        if self.planner.q_star <= self.rover.clearance:
            raise FieldValueError(
                "planner.q_star",
                f"must reach beyond the rover's clearance ({self.rover.clearance:g} m)",
            )
        return self

    def _check_step(self) -> None:
        """Explicit Euler is stable only while the step resolves the fastest parts of the
        model: the wheel on its contact spring, the contact and friction damping on the
        wheel's mass and on its spin (friction regularised over `friction_zone`)."""
        r, sim = self.rover, self.sim
        m = r.wheel_mass * 1.5  # wheel and leg link (quasistatic.LEG_MASS_SHARE)
        load = (r.mass / 6 + m) * 9.81
        slip = r.friction * load / sim.friction_zone  # N s/m, friction's slope
        rates = {
            "contact stiffness": math.sqrt(sim.contact_stiffness / m),
            "contact damping": sim.contact_damping / m,
            "friction on the wheel": slip / m,
            "friction on the wheel's spin": slip * r.wheel_radius**2 / r.wheel_inertia,
        }
        worst = max(rates, key=rates.get)
        if rates[worst] * sim.step > STABLE:
            raise FieldValueError(
                "sim.step",
                f"too long for explicit integration: {worst} needs a step below "
                f"{STABLE / rates[worst]:.2g} s",
            )

    def cost(self) -> list[CostItem]:
        """Besides the GA (once more per objective for the single-objective runs): the longest
        drive's integration and control steps (the planner's step budget at cruise speed)."""
        items = super().cost()
        if self.ga.single_objective:
            runs = 1 + len(self.objectives)
            items[0] = CostItem(
                "evaluations",
                items[0].value * runs,
                f"ga.population x ga.generations x {runs} (single-objective runs)",
            )
        reach = self.planner.max_length * math.dist(self.start, self.goal)
        drive = self.sim.timeout * reach / self.rover.speed + 5.0
        items.append(CostItem("sim_steps", drive / self.sim.step, "the drive's integration steps"))
        items.append(
            CostItem("control_steps", drive * self.sim.control_hz, "the drive's control steps")
        )
        if self.controller.kind == "zenoh":
            wait = max(self.controller.wait_s, self.controller.timeout_s)
            items.append(
                CostItem("lockstep_wait_s", wait, "max(controller.wait_s, controller.timeout_s)")
            )
        return items

    def lockstep(self) -> LockStepSpec | None:
        """With `controller.kind: zenoh` an external agent answers each control step with the
        six wheel speeds (schemas in `sim.kinds.rover.lockstep`)."""
        ctl = self.controller
        if ctl.kind != "zenoh":
            return None
        from sim.kinds.rover import lockstep

        return LockStepSpec(
            agent=ctl.agent,
            timeout_s=ctl.timeout_s,
            on_timeout=ctl.on_timeout,
            wait_s=ctl.wait_s,
            observation_schema=lockstep.OBSERVATION,
            action_schema=lockstep.ACTION,
        )

    @property
    def extent(self) -> XY:
        """m, (size_x, size_y) of the terrain."""
        if self._heightmap is not None:
            ny, nx = self._heightmap.shape
            r = self.terrain.resolution
            return ((nx - 1) * r, (ny - 1) * r)
        assert self.terrain.size is not None
        return self.terrain.size

    @property
    def heightmap(self) -> np.ndarray | None:
        """The file's heights in metres (row index = y), as validated; None if procedural."""
        return self._heightmap


def grid_shape(config: RoverConfig) -> tuple[int, int]:
    """(ny, nx) samples of the terrain grid."""
    if config.heightmap is not None:
        return config.heightmap.shape  # type: ignore[return-value]
    sx, sy = config.extent
    r = config.terrain.resolution
    return (round(sy / r) + 1, round(sx / r) + 1)
