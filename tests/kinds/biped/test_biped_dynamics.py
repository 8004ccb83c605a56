"""Kinematics, leg IK and Newton-Euler of the biped, checked against identities that any
bug breaks: FK(IK(x)) = x, power balance, numpy == CasADi."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from sim.core.scenario import parse_scenario
from sim.kinds.biped import dynamics as dy
from sim.kinds.biped import spatial as sp
from sim.kinds.biped.model import build_model

pytestmark = pytest.mark.xdist_group("test_biped_dynamics")  # one worker: module fixtures once


@pytest.fixture(scope="module")
def model():

    return build_model(parse_scenario("name: t\nkind: biped\n"))


def _random_state(rng, n):
    q = [rng.uniform(-0.4, 0.4, n) for _ in range(14)]
    q[3] = rng.uniform(0.2, 1.5, n)
    q[9] = rng.uniform(0.2, 1.5, n)
    p0 = tuple(rng.normal(size=n) * 0.1 + [0, 0, 0.6][k] for k in range(3))
    yaw = rng.uniform(-0.5, 0.5, n)
    return q, p0, sp.rot(2, np.cos(yaw), np.sin(yaw))


def test_leg_ik_inverts_forward_kinematics(model) -> None:
    rng = np.random.default_rng(3)
    q, p0, r0 = _random_state(rng, 50)
    kin = dy.forward_kinematics(sp.NP, model, p0, r0, q)
    for ik, hip, foot, first in ((dy.leg_ik, 1, 6, 0), (dy.right_leg_ik, 7, 12, 6)):
        angles, dist = ik(sp.NP, model, kin.p[hip], r0, kin.p[foot], kin.R[foot])
        for k in range(6):
            np.testing.assert_allclose(angles[k], q[first + k], atol=1e-10)
        assert np.all(dist < model.reach)


def _motion(t, a, b, c, base_a, base_c):
    """A smooth test motion: joints and pelvis position/yaw with their derivatives."""
    w = 5 * c
    q = [a[i] + b[i] * np.sin(w[i] * t) for i in range(14)]
    qd = [b[i] * w[i] * np.cos(w[i] * t) for i in range(14)]
    qdd = [-b[i] * w[i] ** 2 * np.sin(w[i] * t) for i in range(14)]
    p = tuple(base_a[k] * np.sin(base_c[k] * t) + [0, 0, 0.6][k] for k in range(3))
    v = tuple(base_a[k] * base_c[k] * np.cos(base_c[k] * t) for k in range(3))
    acc = tuple(-base_a[k] * base_c[k] ** 2 * np.sin(base_c[k] * t) for k in range(3))
    yaw, wz, az = 0.3 * np.sin(t), 0.3 * np.cos(t), -0.3 * np.sin(t)
    return q, qd, qdd, p, v, acc, yaw, wz, az


def _frames(model, args, t):
    q, _, _, p, _, _, yaw, _, _ = _motion(t, *args)
    kin = dy.forward_kinematics(sp.NP, model, p, sp.rot(2, np.cos(yaw), np.sin(yaw)), q)
    R = [np.array(r, float) for r in kin.R]
    coms = [
        np.asarray(kin.p[i], float) + R[i] @ np.array(lk.com) for i, lk in enumerate(model.links)
    ]
    return kin, R, coms


def _momenta(model, args, t, links):
    """Linear momentum and angular momentum about the world origin of some links (velocities
    by central differences of the forward kinematics)."""
    h = 1e-6
    _, R, c = _frames(model, args, t)
    _, Rp, cp = _frames(model, args, t + h)
    _, Rm, cm = _frames(model, args, t - h)
    lin, ang = np.zeros(3), np.zeros(3)
    for i in links:
        link = model.links[i]
        v = (cp[i] - cm[i]) / (2 * h)
        wx = (Rp[i] - Rm[i]) / (2 * h) @ R[i].T
        w = np.array([wx[2, 1], wx[0, 2], wx[1, 0]])
        inertia = R[i] @ np.diag(link.inertia) @ R[i].T
        lin += link.mass * v
        ang += np.cross(c[i], link.mass * v) + inertia @ w
    return lin, ang


def _subtree(model, link):
    out = {link}
    for i in range(link + 1, len(model.links)):
        if model.links[i].parent in out:
            out.add(i)
    return sorted(out)


def test_newton_euler_matches_momentum_rates(model) -> None:
    """Each joint's torque is the moment about its axis of the rate of the angular momentum of
    the links beyond it (plus gravity), and the base wrench that of the whole robot: any wrong
    lever, axis, inertia or gyroscopic term breaks it."""
    rng = np.random.default_rng(7)
    a, b, c = rng.uniform(-0.3, 0.3, (3, 14))
    args = (a, b, c + 0.5, rng.uniform(-0.1, 0.1, 3), rng.uniform(1, 3, 3))
    g = np.array(dy.GRAVITY)
    for t in (0.1, 0.7):
        q, qd, qdd, _, _, acc, yaw, wz, az = _motion(t, *args)
        r0 = sp.rot(2, np.cos(yaw), np.sin(yaw))
        dyn = dy.rnea(sp.NP, model, r0, (0, 0, wz), acc, (0, 0, az), q, qd, qdd)
        kin, _, coms = _frames(model, args, t)
        h = 1e-4
        for link in [0, *range(1, len(model.links))]:
            links = _subtree(model, link)
            lp, ap = _momenta(model, args, t + h, links)
            lm, am = _momenta(model, args, t - h, links)
            mass = sum(model.links[i].mass for i in links)
            force = (lp - lm) / (2 * h) - mass * g
            moment_o = (ap - am) / (2 * h) - sum(
                np.cross(coms[i], model.links[i].mass * g) for i in links
            )
            at = np.asarray(kin.p[link], float)
            moment = moment_o - np.cross(at, force)
            if link == 0:
                np.testing.assert_allclose(np.asarray(dyn.f0, float), force, atol=2e-4)
                np.testing.assert_allclose(np.asarray(dyn.n0, float), moment, atol=2e-4)
            else:
                expected = float(np.dot(np.asarray(kin.z[link], float), moment))
                assert float(dyn.tau[link - 1]) == pytest.approx(expected, abs=2e-4), link


def test_numpy_and_casadi_share_one_code(model) -> None:
    rng = np.random.default_rng(1)
    q, _, r0 = _random_state(rng, 1)
    qs = ca.SX.sym("q", 14)
    dyn = dy.rnea(
        sp.CA,
        model,
        r0,
        (0, 0, 0.1),
        (0.1, 0, 0),
        (0, 0, 0),
        [qs[i] for i in range(14)],
        [0.3] * 14,
        [0.5] * 14,
    )
    f = ca.Function("tau", [qs], [ca.vertcat(*dyn.tau)])
    got = np.asarray(f(np.concatenate(q))).ravel()
    ref = dy.rnea(
        sp.NP,
        model,
        r0,
        (0, 0, 0.1),
        (0.1, 0, 0),
        (0, 0, 0),
        q,
        [0.3] * 14,
        [0.5] * 14,
    )
    np.testing.assert_allclose(got, np.concatenate(ref.tau), rtol=1e-12, atol=1e-12)
