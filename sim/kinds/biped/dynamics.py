"""Kinematics, per-leg inverse kinematics and recursive Newton-Euler of the biped tree.

Written once over `sim.kinds.biped.spatial` (numpy arrays or CasADi symbols alike), from the
one description in `sim.kinds.biped.model`. All quantities are in the world frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sim.kinds.biped import spatial as sp
from sim.kinds.biped.model import BipedModel
from sim.kinds.biped.spatial import Mat, Ops, Vec

GRAVITY: Vec = (0.0, 0.0, -9.81)


@dataclass
class Kinematics:
    """Link frames: rotation R, joint origin p, world joint axis z (index = link)."""

    R: list[Mat]
    p: list[Vec]
    z: list[Vec]


@dataclass
class Dynamics:
    """Inverse dynamics: joint torques (N m, index = joint) and the wrench the base needs
    (force f0 and moment n0 about the pelvis origin, world frame): with no other support it is
    the ground's total reaction. `cos`, `sin` are those of the joint angles (reused by
    `contact_torques`)."""

    tau: list[Any]
    f0: Vec
    n0: Vec
    cos: list[Any]
    sin: list[Any]


def forward_kinematics(ops: Ops, model: BipedModel, p0: Vec, r0: Mat, q: list[Any]) -> Kinematics:
    """Link frames for the pelvis pose (p0, r0) and the 14 joint angles q."""
    R: list[Mat] = [r0]
    p: list[Vec] = [p0]
    z: list[Vec] = [sp.ZERO]
    for i, link in enumerate(model.links[1:], start=1):
        rp, pp = R[link.parent], p[link.parent]
        qi = q[i - 1]
        off = sp.matvec_const(rp, link.offset)
        p.append(pp if off is None else sp.add(pp, off))
        z.append(sp.scale(sp.column(rp, link.axis), link.sign))
        R.append(sp.rotate_about(rp, link.axis, ops.cos(qi), link.sign * ops.sin(qi)))
    return Kinematics(R, p, z)


def centre_of_mass(model: BipedModel, kin: Kinematics) -> Vec:
    """The whole robot's centre of mass (world)."""
    total: Vec = sp.ZERO
    for i, link in enumerate(model.links):
        c = sp.matvec_const(kin.R[i], link.com)
        pc = kin.p[i] if c is None else sp.add(kin.p[i], c)
        total = sp.add(total, sp.scale(pc, link.mass))
    return sp.scale(total, 1.0 / model.mass)


def _rot(axis: int, c: Any, s: Any, v: Vec) -> Vec:
    """rot(axis, c, s) v."""
    x, y, z = v
    if axis == 0:
        return (x, c * y - s * z, s * y + c * z)
    if axis == 1:
        return (c * x + s * z, y, -s * x + c * z)
    return (c * x - s * y, s * x + c * y, z)


def _rot_t(axis: int, c: Any, s: Any, v: Vec) -> Vec:
    """rot(axis, c, s)^T v."""
    return _rot(axis, c, -s, v)


def _axis_cross(v: Vec, axis: int, r: Any) -> Vec:
    """v x (r e_axis)."""
    if axis == 0:
        return (0.0, v[2] * r, -v[1] * r)
    if axis == 1:
        return (-v[2] * r, 0.0, v[0] * r)
    return (v[1] * r, -v[0] * r, 0.0)


def _add_axis(v: Vec, axis: int, r: Any) -> Vec:
    out = list(v)
    out[axis] = out[axis] + r
    return tuple(out)  # type: ignore[return-value]


def rnea(
    ops: Ops,
    model: BipedModel,
    r0: Mat,
    w0: Vec,
    a0: Vec,
    alpha0: Vec,
    q: list[Any],
    qd: list[Any],
    qdd: list[Any],
    gravity: Vec = GRAVITY,
) -> Dynamics:
    """Recursive Newton-Euler in link frames with a moving pelvis (rotation r0, angular
    velocity w0, origin acceleration a0, angular acceleration alpha0; world frame), gravity
    as an upward acceleration of the base, no external forces (see `contact_torques`)."""
    n = len(model.links)
    w: list[Vec] = [sp.tmatvec(r0, w0)]
    al: list[Vec] = [sp.tmatvec(r0, alpha0)]
    acc: list[Vec] = [sp.tmatvec(r0, sp.sub(a0, gravity))]
    cs: list[Any] = []
    sn: list[Any] = []
    for i in range(1, n):
        link = model.links[i]
        j, k = link.parent, link.axis
        c, s = ops.cos(q[i - 1]), link.sign * ops.sin(q[i - 1])
        cs.append(c)
        sn.append(s)
        a_o = acc[j]
        if any(link.offset):
            o = link.offset
            a_o = sp.add(
                a_o, sp.add(sp.cross_const(al[j], o), sp.cross(w[j], sp.cross_const(w[j], o)))
            )
        acc.append(_rot_t(k, c, s, a_o))
        wp = _rot_t(k, c, s, w[j])
        rate = link.sign * qd[i - 1]
        w.append(_add_axis(wp, k, rate))
        ap = _add_axis(_rot_t(k, c, s, al[j]), k, link.sign * qdd[i - 1])
        al.append(sp.add(ap, _axis_cross(wp, k, rate)))
    f: list[Vec] = []
    m: list[Vec] = []
    for i, link in enumerate(model.links):
        cm = link.com
        ac = acc[i]
        if any(cm):
            ac = sp.add(
                ac, sp.add(sp.cross_const(al[i], cm), sp.cross(w[i], sp.cross_const(w[i], cm)))
            )
        force = sp.scale(ac, link.mass)
        ix, iy, iz = link.inertia
        wi, ai = w[i], al[i]
        iw = (ix * wi[0], iy * wi[1], iz * wi[2])
        moment = sp.add((ix * ai[0], iy * ai[1], iz * ai[2]), sp.cross(wi, iw))
        if any(cm):
            moment = sp.sub(moment, sp.cross_const(force, cm))  # about the joint origin
        f.append(force)
        m.append(moment)
    tau: list[Any] = [0.0] * (n - 1)
    for i in range(n - 1, 0, -1):
        link = model.links[i]
        j, k = link.parent, link.axis
        tau[i - 1] = link.sign * m[i][k]
        c, s = cs[i - 1], sn[i - 1]
        fp = _rot(k, c, s, f[i])
        mp = _rot(k, c, s, m[i])
        if any(link.offset):
            mp = sp.sub(mp, sp.cross_const(fp, link.offset))
        f[j] = sp.add(f[j], fp)
        m[j] = sp.add(m[j], mp)
    return Dynamics(tau=tau, f0=sp.matvec(r0, f[0]), n0=sp.matvec(r0, m[0]), cos=cs, sin=sn)


def contact_torques(
    model: BipedModel,
    dyn: Dynamics,
    link: int,
    r_link: Mat,
    origin: Vec,
    force: Vec,
    point: Vec,
    moment: Vec,
) -> dict[int, Any]:
    """Joint torques that a ground wrench on `link` (force at `point`, plus a pure moment;
    world frame) takes off the motors, per joint index: J^T w, carried down the chain from the
    link (world rotation r_link, joint origin `origin`) to the pelvis in link frames."""
    fl = sp.tmatvec(r_link, force)
    nl = sp.tmatvec(r_link, sp.add(moment, sp.cross(sp.sub(point, origin), force)))
    out = {}
    i = link
    while i > 0:
        lk = model.links[i]
        out[i - 1] = lk.sign * nl[lk.axis]
        c, s = dyn.cos[i - 1], dyn.sin[i - 1]
        fl = _rot(lk.axis, c, s, fl)
        nl = _rot(lk.axis, c, s, nl)
        if any(lk.offset):
            nl = sp.sub(nl, sp.cross_const(fl, lk.offset))
        i = lk.parent
    return out


def leg_ik(
    ops: Ops, model: BipedModel, hip: Vec, r_pelvis: Mat, ankle: Vec, r_foot: Mat
) -> tuple[list[Any], Any]:
    """Left-leg joint angles (hip yaw, roll, pitch, knee, ankle pitch, roll) that put the ankle
    at `ankle` with the foot at `r_foot`, for the hip joint at `hip`; closed form (hip axes
    meet in one point, ankle axes in another). Returns also the hip-ankle distance: beyond
    `model.reach` the knee is held at its least bend and the pose is not reached."""
    a, b = model.thigh, model.shank
    r = sp.tmatvec(r_foot, sp.sub(hip, ankle))
    dist = ops.sqrt(sp.dot(r, r))
    cos_knee = (sp.dot(r, r) - a * a - b * b) / (2.0 * a * b)
    cos_knee = ops.fmax(ops.fmin(cos_knee, math.cos(model.knee_min)), -0.99)
    knee = ops.acos(cos_knee)
    sin_knee = ops.sqrt(1.0 - cos_knee * cos_knee)
    ankle_roll = ops.atan2(r[1], r[2])
    c = ops.sqrt(r[1] * r[1] + r[2] * r[2])
    beta = ops.atan2(-a * sin_knee, a * cos_knee + b)
    ankle_pitch = beta - ops.atan2(r[0], c)
    m = sp.matmul(sp.transpose(r_pelvis), r_foot)
    m = sp.rotate_about(m, 0, ops.cos(ankle_roll), -ops.sin(ankle_roll))
    k = knee + ankle_pitch
    m = sp.rotate_about(m, 1, ops.cos(k), -ops.sin(k))
    yaw = ops.atan2(-m[0][1], m[1][1])
    roll = ops.atan2(m[2][1], ops.sqrt(m[0][1] * m[0][1] + m[1][1] * m[1][1]))
    pitch = ops.atan2(-m[2][0], m[2][2])
    return [yaw, roll, pitch, knee, ankle_pitch, ankle_roll], dist


def right_leg_ik(
    ops: Ops, model: BipedModel, hip: Vec, r_pelvis: Mat, ankle: Vec, r_foot: Mat
) -> tuple[list[Any], Any]:
    """The right leg is the left leg's mirror image with mirrored axes: solve the mirror."""
    return leg_ik(
        ops,
        model,
        sp.mirror_vec(hip),
        sp.mirror_mat(r_pelvis),
        sp.mirror_vec(ankle),
        sp.mirror_mat(r_foot),
    )
