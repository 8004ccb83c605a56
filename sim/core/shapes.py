"""Object outlines from the YAML: a polygon, rectangle, star or ellipse (metres, object frame).

Kinds that hold a planar object take `object: ObjectShape` (or a field of that type) and
turn it into a counter-clockwise vertex array with `shape_vertices`.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, Field, model_validator

from sim.core import polygon
from sim.core.config import FieldValueError, Length, Strict


class PolygonShape(BaseModel):
    model_config = Strict
    shape: Literal["polygon"]
    vertices: list[tuple[float, float]] = Field(description="m, object frame, counter-clockwise")


class RectangleShape(BaseModel):
    model_config = Strict
    shape: Literal["rectangle"]
    width: Length
    height: Length


class StarShape(BaseModel):
    model_config = Strict
    shape: Literal["star"]
    points: int = Field(ge=3, le=64)
    r_outer: Length
    r_inner: Length

    @model_validator(mode="after")
    def _inner_smaller(self) -> StarShape:
        if self.r_inner >= self.r_outer:
            raise FieldValueError("r_inner", "must be smaller than r_outer")
        return self


class EllipseShape(BaseModel):
    model_config = Strict
    shape: Literal["ellipse"]
    a: Length
    b: Length
    segments: int = Field(default=64, ge=8, le=4096, description="polygon edges")


ObjectShape = Annotated[
    PolygonShape | RectangleShape | StarShape | EllipseShape, Field(discriminator="shape")
]


def shape_vertices(shape: BaseModel) -> np.ndarray:
    """The counter-clockwise polygon an object shape stands for."""
    if isinstance(shape, PolygonShape):
        return np.asarray(shape.vertices, dtype=float).reshape(-1, 2)
    if isinstance(shape, RectangleShape):
        return polygon.rectangle(shape.width, shape.height)
    if isinstance(shape, StarShape):
        return polygon.star(shape.points, shape.r_outer, shape.r_inner)
    assert isinstance(shape, EllipseShape)
    return polygon.ellipse(shape.a, shape.b, shape.segments)
