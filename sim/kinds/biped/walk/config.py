"""Schema of the `biped_walk` kind: the biped walks from a start to a goal over a heightmap
(lecture 20, wavefront footstep planning): fast marching on a speed map of the terrain's
features gives the path, footsteps follow it within the gait's reach and turning limits,
each step's gait comes from the learned model and is refined by IPOPT, the whole walk runs in
Exudyn.

The terrain spans x in [0, size_x], y in [0, size_y] (m), heights z up. It is built at
validation (numpy and scipy only), so a start on an obstacle and a goal the obstacles cut off
from the start are located errors at `start` and `goal`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationInfo, model_validator

from sim.core.config import CostItem, FieldValueError, GAConfig, RefineConfig, ScenarioBase
from sim.core.heightmap import MAX_GRID, HeightmapFile
from sim.kinds.biped.config import LEARNED_MODELS, JointLimits, Robot, WalkConfig

Strict = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
XY = tuple[float, float]


class Ditch(BaseModel):
    """An irregular ditch along a polyline: at each vertex its width and depth (m),
    interpolated along it, with sides `wall` m wide (a smooth fall from the rim)."""

    model_config = Strict
    points: list[XY] = Field(min_length=2, max_length=64, description="m, the centreline")
    width: list[float] = Field(min_length=2, max_length=64, description="m at each vertex")
    depth: list[float] = Field(min_length=2, max_length=64, description="m at each vertex")
    wall: float | list[float] = Field(
        default=0.05, description="m over which a side falls (one, or one per vertex)"
    )

    @model_validator(mode="after")
    def _lengths(self) -> Ditch:
        n = len(self.points)
        walls = self.wall if isinstance(self.wall, list) else [self.wall]
        if isinstance(self.wall, list) and len(walls) != n:
            raise FieldValueError("wall", f"needs one value per point ({n}), got {len(walls)}")
        if min(walls) <= 0 or max(walls) > 5:
            raise FieldValueError("wall", "must lie in (0, 5] m")
        for name in ("width", "depth"):
            values = getattr(self, name)
            if len(values) != n:
                raise FieldValueError(name, f"needs one value per point ({n}), got {len(values)}")
            if min(values) < 0:
                raise FieldValueError(name, "must not be negative")
        return self


class Bump(BaseModel):
    """A smooth hill (height > 0) or hollow (< 0): a Gaussian of `radius` m."""

    model_config = Strict
    center: XY = Field(description="m")
    radius: float = Field(gt=0, le=100, description="m")
    height: float = Field(ge=-10, le=10, description="m")


class Roughness(BaseModel):
    """Seeded relief: smoothed white noise of `amplitude` m rms over `wavelength` m."""

    model_config = Strict
    amplitude: float = Field(default=0.0, ge=0, le=1, description="m rms")
    wavelength: float = Field(default=0.5, gt=0, le=100, description="m")


class WalkTerrain(BaseModel):
    model_config = Strict
    size: XY | None = Field(default=None, description="m; from the heightmap file with one")
    resolution: float = Field(default=0.02, gt=0, le=1, description="m between samples")
    heightmap: HeightmapFile | None = None
    ditches: list[Ditch] = Field(default_factory=list, max_length=16)
    bumps: list[Bump] = Field(default_factory=list, max_length=64)
    roughness: Roughness = Roughness()
    mu: float = Field(default=0.8, gt=0, le=3, description="foot-ground friction coefficient")


class SpeedConfig(BaseModel):
    """The wavefront's speed F = 1 / ((1 + (|grad h| / gradient)^2) (1 + sv / variance)
    (1 + ((h - h_median) / height)^2)) from the height gradient, the roughness as the spherical
    variance sv of the surface normals over `window` m, and the height (Garrido et al. 2013);
    obstacles (F = 0) are where the ground is steeper than `max_slope` or lower than
    `max_depth` below its median level, unless narrower than `step_over` (stepped over)."""

    model_config = Strict
    gradient: float = Field(default=0.1, gt=0, le=10, description="|grad h| scale")
    variance: float = Field(default=0.002, gt=0, le=1, description="spherical variance scale")
    height: float = Field(default=0.05, gt=0, le=10, description="m, height scale")
    window: float = Field(default=0.1, gt=0, le=10, description="m, spherical variance window")
    max_slope: float = Field(default=0.5, gt=0, le=1.5, description="rad")
    max_depth: float = Field(default=0.08, gt=0, le=10, description="m below the median level")
    step_over: float = Field(
        default=0.1, ge=0, le=1, description="m, obstacles narrower than this are stepped over"
    )
    goal_radius: float = Field(default=0.05, gt=0, le=10, description="m, wave source radius")


class FootstepConfig(BaseModel):
    """Footsteps along the path within the gait's reach and turning limits."""

    model_config = Strict
    step_length: float = Field(default=0.16, gt=0, le=1, description="m, nominal")
    min_step: float = Field(default=0.08, gt=0, le=1, description="m, shortest step")
    max_step: float = Field(default=0.26, gt=0, le=1, description="m, longest step")
    max_change: float = Field(default=0.06, gt=0, le=1, description="m, step length change")
    max_turn: float = Field(default=0.2, gt=0, le=0.6, description="rad per step")
    long_turn: float | None = Field(
        default=None,
        gt=0,
        le=1,
        description="m beyond step_length over which the turn limit falls to 0, on a long "
        "step and the one after it (footsteps.turn_limit); none: max_turn at every length",
    )
    max_travel: float | None = Field(
        default=None,
        gt=0,
        le=2,
        description="m, most swing-foot travel (the last step's length plus this one's): "
        "the step after a long one is shortened to keep it where any steppable step does "
        "(footsteps.travel_ok); none: no limit",
    )
    lookahead: float = Field(default=0.35, gt=0, le=10, description="m along the path")
    choose: Literal["aim", "path"] = Field(
        default="aim",
        description="each step: 'aim' turns towards the path point `lookahead` ahead (the "
        "first steppable of a few turns); 'path' takes the steppable step whose midpoint "
        "between the feet lies nearest the path (footsteps._nearest_path_first)",
    )
    flat_tol: float = Field(
        default=0.008, ge=0, le=0.2, description="m of rise below which a step is flat (turns)"
    )
    sole_tol: float = Field(
        default=0.012, gt=0, le=0.2, description="m, ground under a sole off its plane at most"
    )
    goal_tol: float = Field(default=0.2, gt=0, le=10, description="m, arrived within this")
    max_steps: int = Field(default=60, ge=1, le=400)
    steer: bool = Field(
        default=True,
        description="re-anchor each step to the measured stance foot, aimed at its planned "
        "foothold (sim.kinds.biped.walk.steering); off: the joint plan as laid out",
    )

    @model_validator(mode="after")
    def _ordered(self) -> FootstepConfig:
        if not self.min_step <= self.step_length <= self.max_step:
            raise FieldValueError("step_length", "must lie within [min_step, max_step]")
        return self


class WalkGait(BaseModel):
    """Gait settings every step shares; each step's P comes from the learned `model`."""

    model_config = Strict
    model: str = Field(
        default="svr",
        min_length=1,
        max_length=255,
        description="'mlp' or 'svr' (trained on the shipped gait dataset) or a .skops file "
        "a biped run saved (relative to the scenario)",
    )
    step_time: float = Field(default=0.6, gt=0.05, le=10, description="s per step")
    foot_spacing: float | None = Field(default=None, gt=0, le=2, description="m; hip_width")
    samples: int = Field(default=32, ge=8, le=400, description="time samples per step")
    zmp_margin: float = Field(
        default=0.015, ge=0, le=0.5, description="m, as the biped's gait.zmp_margin"
    )
    clearance: float = Field(default=0.02, ge=0, le=0.5, description="m, least swing lift")


class BipedWalkConfig(ScenarioBase):
    """The biped from `start` to `goal` over a heightmap: wavefront path, footsteps, learned
    and refined gaits, the walk in Exudyn."""

    model_config = Strict
    kind: Literal["biped_walk"]
    robot: Robot = Robot()
    limits: JointLimits = JointLimits()
    terrain: WalkTerrain
    start: XY = Field(description="m")
    goal: XY = Field(description="m")
    speed: SpeedConfig = SpeedConfig()
    footsteps: FootstepConfig = FootstepConfig()
    gait: WalkGait = WalkGait()
    # the warm start replaces the GA (Problem.warm_start); its budget is not used
    ga: GAConfig = GAConfig(population=4, generations=1)
    refine: RefineConfig = RefineConfig(solutions=1, max_iter=40)
    verify: WalkConfig = WalkConfig(steps=1)

    _heightmap = PrivateAttr(default=None)
    _model_file: Path | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> BipedWalkConfig:
        from sim.core.files import scenario_file
        from sim.core.heightmap import read_heightmap
        from sim.kinds.biped.walk import terrain as walk_terrain

        folder = (info.context or {}).get("scenario_dir")
        t = self.terrain
        if t.heightmap is not None:
            if t.size is not None:
                raise FieldValueError(
                    "terrain.size", "follows from the heightmap file; leave it out"
                )
            self._heightmap = read_heightmap(t.heightmap, folder)
        elif t.size is None:
            raise FieldValueError("terrain.size", "needed without a heightmap file")
        n = self.grid_shape
        if min(n) < 8 or max(n) > MAX_GRID:
            raise FieldValueError("terrain.resolution", f"gives a {n[1]} x {n[0]} grid (8..4096)")
        if self.gait.model not in LEARNED_MODELS:
            self._model_file = scenario_file(self.gait.model, folder, "gait.model")
        sx, sy = self.extent
        pad = self.robot.foot.l_af + self.robot.hip_width
        for name in ("start", "goal"):
            x, y = getattr(self, name)
            if not (pad <= x <= sx - pad and pad <= y <= sy - pad):
                raise FieldValueError(
                    name,
                    f"({x:g}, {y:g}) is off the terrain [0, {sx:g}] x [0, {sy:g}] m "
                    f"less {pad:.2f} m for the feet",
                )
        if math.dist(self.start, self.goal) <= self.footsteps.goal_tol:
            raise FieldValueError("goal", "is within footsteps.goal_tol of the start")
        ground = walk_terrain.build(self)
        for name in ("start", "goal"):
            why = ground.blocked(getattr(self, name))
            if why:
                raise FieldValueError(name, f"{getattr(self, name)} is on an obstacle: {why}")
        if not ground.connected(self.start, self.goal):
            raise FieldValueError(
                "goal",
                f"{self.goal} cannot be reached from the start {self.start}: obstacles (too "
                "steep or too deep, e.g. a ditch wider than speed.step_over) enclose it",
            )
        return self

    @property
    def heightmap(self):
        return self._heightmap

    @property
    def model_file(self) -> Path | None:
        return self._model_file

    @property
    def extent(self) -> XY:
        if self._heightmap is not None:
            ny, nx = self._heightmap.shape
            r = self.terrain.resolution
            return ((nx - 1) * r, (ny - 1) * r)
        assert self.terrain.size is not None
        return self.terrain.size

    @property
    def grid_shape(self) -> tuple[int, int]:
        if self._heightmap is not None:
            return self._heightmap.shape
        sx, sy = self.terrain.size  # type: ignore[misc]
        r = self.terrain.resolution
        return (round(sy / r) + 1, round(sx / r) + 1)

    def cost(self) -> list[CostItem]:
        """The refinement and the walk: at most `footsteps.max_steps` steps."""
        items = super().cost()[1:]  # no GA
        n = self.footsteps.max_steps
        duration = (n + 1) * self.gait.step_time
        items.append(CostItem("sim_steps", duration / self.verify.step_size, "the walk's steps"))
        items.append(CostItem("control_steps", duration / self.verify.control_dt, "control"))
        return items
