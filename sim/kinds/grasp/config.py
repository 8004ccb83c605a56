"""Schema of the `grasp` scenario kind (units: metres, newtons, seconds, radians)."""

from __future__ import annotations

import math
from functools import cached_property
from typing import Literal

import numpy as np
from pydantic import Field, model_validator

from sim.core import polygon as geometry
from sim.core.config import FieldValueError, ScenarioBase, VerifyBase
from sim.core.shapes import ObjectShape, PolygonShape, shape_vertices


class VerifyConfig(VerifyBase):
    """The Exudyn check of the chosen grasps: disturbances and tolerances."""

    solutions: int = Field(default=4, ge=0, le=50, description="chosen grasps simulated")
    force: float = Field(default=1.0, gt=0, le=1e4, description="N, disturbance force")
    torque: float | None = Field(
        default=None, gt=0, le=1e4, description="N m, disturbance torque; default force x 0.25 size"
    )
    directions: int = Field(default=8, ge=8, le=64)
    phase_s: float = Field(default=0.25, gt=0.01, le=10, description="s per disturbance")
    stiffness: float = Field(default=1e4, gt=0, le=1e8, description="N/m")
    squeeze: float = Field(
        default=2.0,
        ge=0,
        le=100,
        description="largest finger force at rest, in units of the disturbance (force, or "
        "torque / object radius if larger); 0: the fingers just touch",
    )
    mass: float = Field(default=0.5, gt=0, le=1e3, description="kg")
    disp_tol: float = Field(
        default=0.005, gt=0, le=1.0, description="m, largest displacement of a grasp that holds"
    )
    rot_tol: float = Field(
        default=0.05, gt=0, le=math.pi, description="rad, largest rotation of a grasp that holds"
    )


class GraspConfig(ScenarioBase):
    """Multifinger grasp synthesis on a 2D object (lecture 20, form and force closure)."""

    kind: Literal["grasp"]
    object: ObjectShape
    closure: Literal["form", "force"] = Field(
        description="form: frictionless fingers; force: fingers with friction"
    )
    fingers: int | None = Field(default=None, ge=2, le=8, description="default 4 form, 3 force")
    mu: float = Field(default=0.0, ge=0, le=2, description="finger friction coefficient")
    boundary_points: int = Field(default=64, ge=8, le=4096)
    min_spacing: float | None = Field(
        default=None, gt=0, le=100, description="m between fingers; default 1.5 x sample spacing"
    )
    finger_radius: float | None = Field(
        default=None,
        gt=0,
        le=100,
        description="m, fingertip radius: contacts keep this far from sharp corners and the "
        "Exudyn fingers are spheres of it; default 5 % of the object's radius about its CG",
    )
    friction_margin: float = Field(
        default=0.7,
        gt=0,
        le=1,
        description="share of mu the synthesis may rely on (force closure with friction "
        "coefficient friction_margin x mu), so that a squeeze stays inside the real cones",
    )
    min_closure_margin: float = Field(
        default=0.02,
        ge=0,
        le=1,
        description="how far from losing closure a grasp must be (escape score, unitless)",
    )
    verify: VerifyConfig = VerifyConfig()

    @model_validator(mode="after")
    def _consistent(self) -> GraspConfig:
        problem = geometry.polygon_problem(self.vertices)
        if problem:
            field = "object.vertices" if isinstance(self.object, PolygonShape) else "object"
            raise FieldValueError(field, f"polygon {problem}")
        if self.closure == "form":
            if self.mu != 0:
                raise FieldValueError("mu", "form closure uses frictionless fingers: must be 0")
            if self.finger_count < 4:
                raise FieldValueError("fingers", "form closure in the plane needs at least 4")
        else:
            if self.mu <= 0:
                raise FieldValueError("mu", "force closure needs friction: must be > 0")
            if self.finger_count < 3:
                raise FieldValueError("fingers", "force closure in the plane needs at least 3")
        if self.boundary_points < 2 * self.finger_count:
            raise FieldValueError(
                "boundary_points",
                f"{self.boundary_points} must be at least twice the "
                f"number of fingers ({self.finger_count})",
            )
        if self.finger_count * self.spacing > geometry.perimeter(self.vertices):
            raise FieldValueError(
                "min_spacing",
                f"{self.finger_count} fingers {self.spacing:g} m apart do not fit on a "
                f"perimeter of {geometry.perimeter(self.vertices):g} m",
            )
        lo, hi = geometry.usable_span(self.vertices, self.fingertip)
        if np.sum(np.maximum(hi - lo, 0.0)) < self.finger_count * self.spacing:
            raise FieldValueError(
                "finger_radius",
                f"fingertips of {self.fingertip:g} m, kept clear of the corners, leave too "
                f"little of the edges for {self.finger_count} fingers {self.spacing:g} m apart",
            )
        return self

    @property
    def fingertip(self) -> float:
        """Fingertip radius in metres (finger_radius or its default)."""
        if self.finger_radius is not None:
            return self.finger_radius
        c = geometry.centroid(self.vertices)
        return 0.05 * float(np.max(np.linalg.norm(self.vertices - c, axis=1)))

    @property
    def design_mu(self) -> float:
        """The friction coefficient the synthesis works with."""
        return self.friction_margin * self.mu

    @cached_property
    def vertices(self) -> np.ndarray:
        return shape_vertices(self.object)

    @property
    def finger_count(self) -> int:
        return self.fingers or (4 if self.closure == "form" else 3)

    @property
    def spacing(self) -> float:
        if self.min_spacing is not None:
            return self.min_spacing
        return 1.5 * geometry.perimeter(self.vertices) / self.boundary_points
