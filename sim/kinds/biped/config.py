"""Schema of the `biped` kind: a 14-DOF child-sized biped, one walking step optimised for
minimum work under the ZMP constraint (lecture 20), then walked in Exudyn.

Units: metres, kilograms, seconds, newtons, radians. Frames: x forward (walking direction),
y left, z up; every joint angle is zero with the robot standing straight, feet flat.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationInfo, model_validator

from sim.core.config import (
    ControllerConfig,
    CostItem,
    FieldValueError,
    GAConfig,
    RefineConfig,
    ScenarioBase,
    VerifyBase,
)
from sim.core.files import scenario_file
from sim.core.kind import LockStepSpec

Strict = ConfigDict(extra="forbid", frozen=True)
Mass = Annotated[float, Field(gt=0, le=1000, description="kg")]
Length = Annotated[float, Field(gt=0, le=10, description="m")]
Inertia = tuple[float, float, float] | None
#: `gait.warm_start` names of the models trained on the shipped dataset (`learned.MODELS`)
LEARNED_MODELS = ("mlp", "svr")


class Link(BaseModel):
    """A rigid link: mass and optional principal moments about its centre of mass (default:
    a uniform box of the link's size, see `sim.kinds.biped.model`)."""

    model_config = Strict
    mass: Mass
    inertia: Inertia = Field(
        default=None, description="kg m^2, (Ixx, Iyy, Izz) about the COM in the link frame"
    )

    @model_validator(mode="after")
    def _positive(self) -> Link:
        if self.inertia is not None and min(self.inertia) <= 0:
            raise FieldValueError("inertia", "principal moments must be > 0")
        if self.inertia is not None:
            a, b, c = sorted(self.inertia)
            if a + b < c * (1 - 1e-9):
                raise FieldValueError("inertia", "violates the triangle inequality Ia + Ib >= Ic")
        return self


class Foot(BaseModel):
    """The sole, a rectangle about the ankle's projection (the lecture's L_af, L_ab, L_fw)."""

    model_config = Strict
    l_af: float = Field(default=0.12, gt=0, le=1, description="m, ankle to toe (L_af)")
    l_ab: float = Field(default=0.06, gt=0, le=1, description="m, ankle to heel (L_ab)")
    l_fw: float = Field(default=0.10, gt=0, le=1, description="m, foot width (L_fw)")
    mass: Mass = 0.6
    inertia: Inertia = Field(default=None, description="kg m^2 about the foot's COM")


class Robot(BaseModel):
    """Link masses, lengths and inertias; defaults: a child-sized robot, about 1.1 m, 24 kg."""

    model_config = Strict
    hip_width: Length = Field(default=0.16, description="m between the two hip joints")
    thigh_length: Length = Field(default=0.30, description="m, hip to knee")
    shank_length: Length = Field(default=0.30, description="m, knee to ankle")
    ankle_height: Length = Field(default=0.05, description="m, ankle axes above the sole")
    waist_height: Length = Field(default=0.08, description="m, hip joints to the waist joints")
    torso_length: Length = Field(default=0.40, description="m, waist to shoulders")
    pelvis: Link = Link(mass=4.0)
    torso: Link = Link(mass=10.0)
    thigh: Link = Link(mass=2.5)
    shank: Link = Link(mass=1.8)
    foot: Foot = Foot()
    motor_mass: float = Field(
        default=0.2,
        gt=0,
        le=100,
        description="kg of each small link between two joints that meet at one point "
        "(hip yaw, hip roll, ankle pitch, waist pitch)",
    )
    knee_min: float = Field(
        default=0.08,
        ge=0.01,
        le=1.0,
        description="rad, least knee bend (a straight knee is "
        "singular for the leg's inverse kinematics)",
    )

    @property
    def leg_reach(self) -> float:
        """Hip-joint-to-ankle distance with the knee at its least bend, m."""
        a, b = self.thigh_length, self.shank_length
        return math.sqrt(a * a + b * b + 2 * a * b * math.cos(self.knee_min))

    @property
    def total_mass(self) -> float:
        legs = 2 * (self.thigh.mass + self.shank.mass + self.foot.mass + 3 * self.motor_mass)
        return self.pelvis.mass + self.torso.mass + self.motor_mass + legs


class JointLimits(BaseModel):
    """Lower and upper joint limits (rad); the same for both legs (mirrored roll and yaw)."""

    model_config = Strict
    hip_yaw: tuple[float, float] = (-0.8, 0.8)
    hip_roll: tuple[float, float] = (-0.5, 0.5)
    hip_pitch: tuple[float, float] = (-1.6, 0.7)
    knee: tuple[float, float] = (0.0, 2.4)
    ankle_pitch: tuple[float, float] = (-1.0, 1.0)
    ankle_roll: tuple[float, float] = (-0.5, 0.5)
    torso_pitch: tuple[float, float] = (-0.6, 0.6)
    torso_roll: tuple[float, float] = (-0.4, 0.4)

    @model_validator(mode="after")
    def _ordered(self) -> JointLimits:
        for name in type(self).model_fields:
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise FieldValueError(name, f"lower limit {lo:g} must be below upper {hi:g}")
        return self


class FlatTerrain(BaseModel):
    model_config = Strict
    type: Literal["flat"]
    mu: float = Field(default=0.8, gt=0, le=3, description="foot-ground friction coefficient")


class SlopeTerrain(BaseModel):
    model_config = Strict
    type: Literal["slope"]
    angle: float = Field(
        ge=-0.6, le=0.6, description="rad, > 0 walking uphill, < 0 downhill (the dataset's θ)"
    )
    mu: float = Field(default=0.8, gt=0, le=3, description="foot-ground friction coefficient")


class StairsTerrain(BaseModel):
    model_config = Strict
    type: Literal["stairs"]
    height: float = Field(
        ge=-0.3, le=0.3, description="m per stair, > 0 up, < 0 down; a tread is one step long"
    )
    mu: float = Field(default=0.8, gt=0, le=3, description="foot-ground friction coefficient")


Terrain = Annotated[FlatTerrain | SlopeTerrain | StairsTerrain, Field(discriminator="type")]


class Gait(BaseModel):
    """One step from t0 to tc: DSP1 [t0, td1], SSP [td1, td2], DSP2 [td2, tc]."""

    model_config = Strict
    step_length: float = Field(
        default=0.16, gt=0, le=5, description="m, horizontal, stance ankle to the next foothold"
    )
    step_time: float = Field(default=0.6, gt=0.05, le=10, description="s, t_c - t_0")
    turn: float = Field(
        default=0.0, ge=-0.6, le=0.6, description="rad, turning angle per step, > 0 to the left"
    )
    foot_spacing: float | None = Field(
        default=None, gt=0, le=2, description="m between the ankles sideways; default hip_width"
    )
    rear_length: float | None = Field(
        default=None,
        gt=0,
        le=5,
        description="m, the rear foot's step at lift-off (the last step's length); default "
        "step_length, steady walking",
    )
    rear_turn: float | None = Field(
        default=None, ge=-0.6, le=0.6, description="rad, the last step's turn; default turn"
    )
    torso_lean: float = Field(default=0.0, ge=-0.5, le=0.5, description="rad, forward > 0")
    samples: int = Field(
        default=32, ge=8, le=400, description="time samples per step for W and the constraints"
    )
    dense_factor: int = Field(
        default=3,
        ge=1,
        le=9,
        description="IPOPT samples the ZMP this many times as densely (odd: the GA's samples "
        "are among them)",
    )
    zmp_margin: float = Field(
        default=0.015,
        ge=0,
        le=0.5,
        description="m the ZMP keeps inside the support polygon (at 5 mm every optimum sat on "
        "the foot's inner edge and the walk rolled the foot: 1.18x the planned work walked; "
        "at 15 mm 1.01x, for 4 % more planned work)",
    )
    clearance: float = Field(
        default=0.02, ge=0, le=0.5, description="m, least lift of the swing foot's sole"
    )
    min_normal_force: float = Field(
        default=0.1, ge=0, le=1, description="least normal ground force, share of the weight"
    )
    warm_start: str | None = Field(
        default=None,
        min_length=1,
        max_length=255,
        description="start IPOPT from a learned gait instead of running the GA: 'mlp' or "
        "'svr' (trained on the gait dataset shipped with the kind, sim/kinds/biped/data), or "
        "a model file a run saved (gait_model.skops, relative to the scenario)",
    )


class Push(BaseModel):
    """A sideways shove during the walk: does the robot stay up?"""

    model_config = Strict
    force: float = Field(ge=-2000, le=2000, description="N, to the robot's left (negative: right)")
    at: float = Field(default=1.0, ge=0, le=100, description="s into the walk")
    duration: float = Field(default=0.1, gt=0, le=5, description="s the force lasts")


class WalkConfig(VerifyBase):
    """The Exudyn check: the optimised step walked for several steps."""

    solutions: int = Field(default=1, ge=0, le=10, description="best gaits walked")
    steps: int = Field(default=4, ge=1, le=100, description="steps walked")
    control_dt: float = Field(default=0.005, gt=0, le=0.1, description="s per control step")
    step_size: float = Field(default=1e-4, gt=0, le=0.01, description="s, integration step")
    integrator: Literal["euler", "rk44"] = Field(
        default="euler",
        description="explicit integrator: Exudyn's ExplicitEuler (cheap steps) or RK44; the "
        "PD gains are capped for stability at step_size",
    )
    contact_stiffness: float = Field(default=2e5, gt=0, le=1e9, description="N/m per sphere")
    contact_damping: float = Field(default=300.0, ge=0, le=1e7, description="N s/m per sphere")
    friction_zone: float = Field(
        default=0.1,
        gt=0,
        le=1,
        description="m/s, slip speed below which friction is viscous (Exudyn's regularised "
        "Coulomb; smaller: less creep, but stiffer: at 0.01 the explicit integrator chatters "
        "at the stance foot, see verification.chatter_share)",
    )
    sphere_radius: float = Field(default=0.01, gt=0, le=0.1, description="m, foot spheres")
    contact_parking: bool = Field(
        default=True,
        description="switch a foot's contact off for a control step when it cannot reach the "
        "ground in it (each foot sphere costs Exudyn a pass over the whole tree per step; "
        "checked: verification.parked_touching counts control steps a parked foot could "
        "have touched in)",
    )
    bandwidth: float = Field(
        default=10.0, gt=0, le=500, description="rad/s, joint PD bandwidth (gains from inertia)"
    )
    balance_gain: float = Field(
        default=2.0,
        ge=0,
        le=10,
        description="rad per rad: the default controller's stance-ankle lean against the "
        "pelvis' measured pitch and roll (0: the plan alone)",
    )
    balance_rate_gain: float = Field(
        default=0.1, ge=0, le=10, description="s, the same against their rates"
    )
    push: Push | None = Field(
        default=None, description="a lateral push on the pelvis during the walk (none: no push)"
    )
    fall_height: float = Field(
        default=0.6, gt=0, le=1, description="fallen: pelvis below this share of its planned height"
    )


class BipedController(ControllerConfig):
    agent: str = Field(
        default="biped", pattern=r"^[A-Za-z0-9_-]{1,64}$", description="agent name in the keys"
    )


class BipedConfig(ScenarioBase):
    """14-DOF biped: energy-optimal step under the ZMP constraint (lecture 20)."""

    kind: Literal["biped"]
    robot: Robot = Robot()
    limits: JointLimits = JointLimits()
    terrain: Terrain = FlatTerrain(type="flat")
    gait: Gait = Gait()
    ga: GAConfig = GAConfig(population=40, generations=30)
    refine: RefineConfig = RefineConfig(solutions=1, max_iter=60)
    verify: WalkConfig = WalkConfig()
    controller: BipedController = BipedController()

    _warm_start_file: Path | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> BipedConfig:
        r, g, t = self.robot, self.gait, self.terrain
        if g.warm_start is not None and g.warm_start not in LEARNED_MODELS:
            folder = (info.context or {}).get("scenario_dir")
            self._warm_start_file = scenario_file(g.warm_start, folder, "gait.warm_start")
        if g.dense_factor % 2 == 0:
            raise FieldValueError("gait.dense_factor", "must be odd")
        rise = self.rise
        half = 0.5 * math.hypot(g.step_length, rise)
        if half > 0.95 * r.leg_reach:
            raise FieldValueError(
                "gait.step_length",
                f"a step of {g.step_length:g} m (rise {rise:g} m) needs legs reaching "
                f"{half / 0.95:.3f} m from hip to ankle; these reach {r.leg_reach:.3f} m",
            )
        if isinstance(t, StairsTerrain):
            if r.foot.l_af + r.foot.l_ab > g.step_length:
                raise FieldValueError(
                    "gait.step_length",
                    f"a tread of {g.step_length:g} m (one step) cannot hold a foot of "
                    f"{r.foot.l_ab + r.foot.l_af:g} m",
                )
            if abs(t.height) > 0.5 * r.shank_length:
                raise FieldValueError(
                    "terrain.height", f"stairs higher than half the shank ({r.shank_length:g} m)"
                )
        if g.turn != 0.0 and not isinstance(t, FlatTerrain):
            raise FieldValueError(
                "gait.turn", "turning is walked on flat ground only (terrain.type: flat)"
            )
        if isinstance(t, SlopeTerrain) and math.tan(abs(t.angle)) >= t.mu:
            raise FieldValueError(
                "terrain.angle",
                f"the feet slide on a slope of {t.angle:g} rad: tan|angle| = "
                f"{math.tan(abs(t.angle)):.3f} is not below mu = {t.mu:g}",
            )
        if self.spacing < r.foot.l_fw:
            raise FieldValueError(
                "gait.foot_spacing",
                f"feet {self.spacing:g} m apart overlap (foot width {r.foot.l_fw:g} m)",
            )
        return self

    def cost(self) -> list[CostItem]:
        """Besides the GA: the walk's integration and control steps."""
        v = self.verify
        duration = (v.steps + 1) * self.gait.step_time
        items = super().cost()
        items.append(CostItem("sim_steps", duration / v.step_size, "the walk's integration steps"))
        items.append(CostItem("control_steps", duration / v.control_dt, "the walk's control steps"))
        if self.controller.kind == "zenoh":
            wait = max(self.controller.wait_s, self.controller.timeout_s)
            items.append(
                CostItem("lockstep_wait_s", wait, "max(controller.wait_s, controller.timeout_s)")
            )
        return items

    def lockstep(self) -> LockStepSpec | None:
        """With `controller.kind: zenoh` an external agent sets the joint targets each control
        step (schemas in `sim.kinds.biped.lockstep`)."""
        ctl = self.controller
        if ctl.kind != "zenoh":
            return None
        from sim.kinds.biped import lockstep

        return LockStepSpec(
            agent=ctl.agent,
            timeout_s=ctl.timeout_s,
            on_timeout=ctl.on_timeout,
            wait_s=ctl.wait_s,
            observation_schema=lockstep.OBSERVATION,
            action_schema=lockstep.ACTION,
        )

    @property
    def warm_start_file(self) -> Path | None:
        """The model file `gait.warm_start` names, resolved (None for 'mlp', 'svr' or none)."""
        return self._warm_start_file

    @property
    def spacing(self) -> float:
        """Lateral distance between the ankles, m."""
        return (
            self.gait.foot_spacing if self.gait.foot_spacing is not None else self.robot.hip_width
        )

    @property
    def rise(self) -> float:
        """Height gained per step, m (slope: L tan(angle); stairs: the stair height)."""
        t = self.terrain
        if isinstance(t, SlopeTerrain):
            return self.gait.step_length * math.tan(t.angle)
        if isinstance(t, StairsTerrain):
            return t.height
        return 0.0

    @property
    def slope(self) -> float:
        """Ground inclination under the feet, rad (0 on flat ground and stairs)."""
        return self.terrain.angle if isinstance(self.terrain, SlopeTerrain) else 0.0
