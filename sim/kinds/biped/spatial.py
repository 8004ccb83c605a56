"""3D vector algebra written once for numpy arrays and CasADi symbols.

A vector is a tuple of 3 scalars, a matrix a tuple of 3 rows; a scalar is a float, a numpy
array (any shape: the whole GA population times the time samples, broadcast elementwise) or a
CasADi SX/MX expression. Only elementwise arithmetic and the functions of an `Ops` namespace
are used, so one piece of code gives both the vectorised numpy evaluation (the GA) and the
CasADi graph (IPOPT's refinement).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

Scalar = Any
Vec = tuple[Scalar, Scalar, Scalar]
Mat = tuple[Vec, Vec, Vec]


@dataclass(frozen=True)
class Ops:
    """The elementwise functions the shared code may call."""

    sin: Any
    cos: Any
    sqrt: Any
    atan2: Any
    acos: Any
    fmin: Any
    fmax: Any
    floor: Any
    where: Any  # where(condition, a, b)
    fabs: Any


NP = Ops(
    sin=np.sin,
    cos=np.cos,
    sqrt=np.sqrt,
    atan2=np.arctan2,
    acos=np.arccos,
    fmin=np.minimum,
    fmax=np.maximum,
    floor=np.floor,
    where=np.where,
    fabs=np.abs,
)
CA = Ops(
    sin=ca.sin,
    cos=ca.cos,
    sqrt=ca.sqrt,
    atan2=ca.atan2,
    acos=ca.acos,
    fmin=ca.fmin,
    fmax=ca.fmax,
    floor=ca.floor,
    where=ca.if_else,
    fabs=ca.fabs,
)

I3: Mat = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
ZERO: Vec = (0.0, 0.0, 0.0)


def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec, s: Scalar) -> Vec:
    return (a[0] * s, a[1] * s, a[2] * s)


def dot(a: Vec, b: Vec) -> Scalar:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def cross_const(a: Vec, c: tuple[float, float, float]) -> Vec:
    """a x c for a constant c, skipping its zero components."""

    def term(x, cx, y, cy):
        parts = []
        if cx != 0.0:
            parts.append(x * cx)
        if cy != 0.0:
            parts.append(-(y * cy))
        if not parts:
            return 0.0
        return parts[0] if len(parts) == 1 else parts[0] + parts[1]

    return (
        term(a[1], c[2], a[2], c[1]),
        term(a[2], c[0], a[0], c[2]),
        term(a[0], c[1], a[1], c[0]),
    )


def matvec(m: Mat, v: Vec) -> Vec:
    return (dot(m[0], v), dot(m[1], v), dot(m[2], v))


def tmatvec(m: Mat, v: Vec) -> Vec:
    """m^T v."""
    return (
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    )


def column(m: Mat, j: int) -> Vec:
    return (m[0][j], m[1][j], m[2][j])


def transpose(m: Mat) -> Mat:
    return (column(m, 0), column(m, 1), column(m, 2))


def matmul(a: Mat, b: Mat) -> Mat:
    bt = transpose(b)
    return tuple(tuple(dot(row, col) for col in bt) for row in a)  # type: ignore[return-value]


def matvec_const(m: Mat, v: tuple[float, float, float]) -> Vec | None:
    """m v for a constant v, skipping its zero components; None for the zero vector."""
    ks = [k for k in range(3) if v[k] != 0.0]
    if not ks:
        return None
    out = []
    for row in m:
        acc = row[ks[0]] * v[ks[0]]
        for k in ks[1:]:
            acc = acc + row[k] * v[k]
        out.append(acc)
    return tuple(out)  # type: ignore[return-value]


def const_vec(v) -> Vec:
    return (float(v[0]), float(v[1]), float(v[2]))


def scaled_axis(axis: int, s: Scalar) -> Vec:
    out = [0.0, 0.0, 0.0]
    out[axis] = s
    return tuple(out)  # type: ignore[return-value]


def rot(axis: int, c: Scalar, s: Scalar) -> Mat:
    """Rotation about a principal axis by the angle of cosine c and sine s."""
    if axis == 0:
        return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))
    if axis == 1:
        return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def rotate_about(m: Mat, axis: int, c: Scalar, s: Scalar) -> Mat:
    """m @ rot(axis, c, s), touching only the two columns that change."""
    cols = [column(m, 0), column(m, 1), column(m, 2)]
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    ci, cj = cols[i], cols[j]
    cols[i] = add(scale(ci, c), scale(cj, s))
    cols[j] = sub(scale(cj, c), scale(ci, s))
    return transpose(tuple(cols))  # type: ignore[arg-type]


def mirror_vec(v: Vec) -> Vec:
    """The image under y -> -y."""
    return (v[0], -v[1], v[2])


def mirror_mat(m: Mat) -> Mat:
    """S m S with S = diag(1, -1, 1): a rotation's mirror image."""
    s = (1.0, -1.0, 1.0)
    return tuple(tuple(m[i][j] * (s[i] * s[j]) for j in range(3)) for i in range(3))  # type: ignore[return-value]


def inertia_world(r: Mat, diag: tuple[float, float, float], w: Vec) -> Vec:
    """(R diag(I) R^T) w without forming the matrix."""
    local = tmatvec(r, w)
    return matvec(r, (diag[0] * local[0], diag[1] * local[1], diag[2] * local[2]))
