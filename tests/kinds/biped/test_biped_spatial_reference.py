"""The tuple vector algebra shared by numpy and CasADi, against numpy's own linear algebra on
random inputs (arrays of samples and CasADi symbols alike)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from sim.kinds.biped import spatial as sp


def _arr(v) -> np.ndarray:
    """A tuple vector or matrix of (arrays of) scalars as an array, sample axis last."""
    return np.array([np.asarray(x, float) if not isinstance(x, tuple) else _arr(x) for x in v])


def _vecs(rng, n=5):
    """A vector of arrays of n samples (the GA's vectorised form)."""
    return tuple(rng.normal(size=n) for _ in range(3))


def _rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _mat(m: np.ndarray):
    return tuple(tuple(float(x) for x in row) for row in m)


def test_vector_operations_match_numpy() -> None:
    """add, sub, scale, dot, cross on arrays of samples equal numpy's row by row."""
    rng = np.random.default_rng(1)
    a, b = _vecs(rng), _vecs(rng)
    s = rng.normal(size=5)
    A, B = _arr(a).T, _arr(b).T  # (n, 3)
    np.testing.assert_allclose(_arr(sp.add(a, b)).T, A + B)
    np.testing.assert_allclose(_arr(sp.sub(a, b)).T, A - B)
    np.testing.assert_allclose(_arr(sp.scale(a, s)).T, A * s[:, None])
    np.testing.assert_allclose(np.asarray(sp.dot(a, b)), np.einsum("ij,ij->i", A, B))
    np.testing.assert_allclose(_arr(sp.cross(a, b)).T, np.cross(A, B))


def test_cross_const_skips_zeros_and_equals_the_cross_product() -> None:
    """a x c for constants with every pattern of zero components (and negative ones)."""
    rng = np.random.default_rng(2)
    a = _vecs(rng)
    A = _arr(a).T
    for mask in range(8):
        c = tuple(
            float(rng.uniform(0.5, 2) * (-1) ** k) if mask >> k & 1 else 0.0 for k in range(3)
        )
        got = sp.cross_const(a, c)
        want = np.cross(A, np.array(c))
        for k in range(3):
            np.testing.assert_allclose(np.broadcast_to(got[k], (5,)), want[:, k], atol=1e-15)
    assert sp.cross_const(a, (0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)


def test_matrix_operations_match_numpy() -> None:
    """matvec, tmatvec, column, transpose, matmul, matvec_const against numpy on random
    matrices (constant ones times vectors of samples)."""
    rng = np.random.default_rng(3)
    M, N = rng.normal(size=(2, 3, 3))
    m, n = _mat(M), _mat(N)
    v = _vecs(rng)
    V = _arr(v)  # (3, n)
    np.testing.assert_allclose(_arr(sp.matvec(m, v)), M @ V)
    np.testing.assert_allclose(_arr(sp.tmatvec(m, v)), M.T @ V)
    for j in range(3):
        np.testing.assert_allclose(sp.column(m, j), M[:, j])
    np.testing.assert_allclose(_arr(sp.transpose(m)), M.T)
    np.testing.assert_allclose(_arr(sp.matmul(m, n)), M @ N)
    np.testing.assert_allclose(_arr(sp.matmul(n, m)), N @ M)
    for mask in range(1, 8):
        c = tuple(float(rng.normal()) if mask >> k & 1 else 0.0 for k in range(3))
        np.testing.assert_allclose(sp.matvec_const(m, c), M @ np.array(c))
    assert sp.matvec_const(m, (0.0, 0.0, 0.0)) is None
    assert sp.const_vec(np.array([1, 2, 3])) == (1.0, 2.0, 3.0)
    assert all(type(x) is float for x in sp.const_vec(np.array([1, 2, 3])))
    assert sp.scaled_axis(1, 2.5) == (0.0, 2.5, 0.0)
    assert sp.scaled_axis(0, -1.0) == (-1.0, 0.0, 0.0)
    assert sp.scaled_axis(2, 3.0) == (0.0, 0.0, 3.0)


def _rodrigues(axis: int, angle: float) -> np.ndarray:
    """Rotation by `angle` about the principal axis `axis` (Rodrigues)."""
    e = np.eye(3)[axis]
    k = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def test_principal_rotations_are_right_handed() -> None:
    """rot(axis) is Rodrigues' rotation about x, y, z; rotate_about(m) is m @ rot."""
    rng = np.random.default_rng(4)
    R = _rotation(rng)
    for axis in range(3):
        for angle in (-2.0, -0.4, 0.3, 1.7):
            c, s = math.cos(angle), math.sin(angle)
            np.testing.assert_allclose(_arr(sp.rot(axis, c, s)), _rodrigues(axis, angle))
            got = sp.rotate_about(_mat(R), axis, c, s)
            np.testing.assert_allclose(_arr(got), R @ _rodrigues(axis, angle), atol=1e-14)
    # a quarter turn about z takes x to y, about x takes y to z, about y takes z to x
    np.testing.assert_allclose(_arr(sp.rot(2, 0.0, 1.0)) @ [1, 0, 0], [0, 1, 0])
    np.testing.assert_allclose(_arr(sp.rot(0, 0.0, 1.0)) @ [0, 1, 0], [0, 0, 1])
    np.testing.assert_allclose(_arr(sp.rot(1, 0.0, 1.0)) @ [0, 0, 1], [1, 0, 0])


def test_mirror_and_world_inertia() -> None:
    """mirror_vec/mirror_mat are y -> -y and S R S; inertia_world is R diag(I) R^T w."""
    rng = np.random.default_rng(5)
    S = np.diag([1.0, -1.0, 1.0])
    for _ in range(5):
        R = _rotation(rng)
        w = rng.normal(size=3)
        diag = tuple(rng.uniform(0.1, 2.0, 3))
        assert sp.mirror_vec(tuple(w)) == pytest.approx(tuple(S @ w))
        np.testing.assert_allclose(_arr(sp.mirror_mat(_mat(R))), S @ R @ S)
        got = sp.inertia_world(_mat(R), diag, tuple(w))
        np.testing.assert_allclose(got, R @ np.diag(diag) @ R.T @ w, atol=1e-14)


def test_ops_namespaces_compute_what_they_name() -> None:
    """Each function of NP and CA gives the value its name says, on numbers (CasADi through a
    Function), including where()'s branch order."""
    x, y = 0.3, -0.7
    want = {
        "sin": math.sin(x),
        "cos": math.cos(x),
        "sqrt": math.sqrt(x),
        "acos": math.acos(x),
        "floor": math.floor(-1.5),
        "fabs": abs(y),
        "atan2": math.atan2(y, x),
        "fmin": min(x, y),
        "fmax": max(x, y),
        "where_true": x,
        "where_false": y,
    }
    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    for ops in (sp.NP, sp.CA):

        def value(expr, ops=ops):
            if ops is sp.CA:
                return float(ca.Function("f", [a, b], [expr])(x, y))
            return float(expr)

        xa, ya = (a, b) if ops is sp.CA else (np.float64(x), np.float64(y))
        got = {
            "sin": value(ops.sin(xa)),
            "cos": value(ops.cos(xa)),
            "sqrt": value(ops.sqrt(xa)),
            "acos": value(ops.acos(xa)),
            "floor": value(ops.floor(xa - 1.8)),
            "fabs": value(ops.fabs(ya)),
            "atan2": value(ops.atan2(ya, xa)),
            "fmin": value(ops.fmin(xa, ya)),
            "fmax": value(ops.fmax(xa, ya)),
            "where_true": value(ops.where(xa > ya, xa, ya)),
            "where_false": value(ops.where(xa < ya, xa, ya)),
        }
        assert got == pytest.approx(want, abs=1e-15), ops


def test_casadi_symbols_give_the_numbers() -> None:
    """The same functions on CasADi symbols evaluate to numpy's results."""
    rng = np.random.default_rng(6)
    M = _rotation(rng)
    a_num, b_num = rng.normal(size=(2, 3))
    a = ca.SX.sym("a", 3)
    b = ca.SX.sym("b", 3)
    av, bv = (a[0], a[1], a[2]), (b[0], b[1], b[2])
    m = _mat(M)
    exprs = [
        *sp.cross(av, bv),
        *sp.cross_const(av, (0.0, 2.0, -1.0)),
        *sp.matvec(m, av),
        *sp.tmatvec(m, bv),
        sp.dot(av, bv),
    ]
    f = ca.Function("f", [a, b], [ca.vertcat(*exprs)])
    got = np.asarray(f(a_num, b_num), float).ravel()
    want = np.concatenate(
        [
            np.cross(a_num, b_num),
            np.cross(a_num, [0.0, 2.0, -1.0]),
            M @ a_num,
            M.T @ b_num,
            [a_num @ b_num],
        ]
    )
    np.testing.assert_allclose(got, want, atol=1e-14)


def test_constants() -> None:
    """I3 is the identity, ZERO the zero vector."""
    np.testing.assert_array_equal(_arr(sp.I3), np.eye(3))
    assert sp.ZERO == (0.0, 0.0, 0.0)
