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
class Dynamics(Kinematics):
    """Kinematics plus the inverse dynamics: joint torques (N m, index = joint) and the wrench
    the base needs (force f0 and moment n0 about the pelvis origin): with no other support it
    is the ground's total reaction. `com` is the whole robot's centre of mass."""

    tau: list[Any]
    f0: Vec
    n0: Vec
    com: Vec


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


def rnea(
    ops: Ops,
    model: BipedModel,
    p0: Vec,
    r0: Mat,
    v0: Vec,
    w0: Vec,
    a0: Vec,
    alpha0: Vec,
    q: list[Any],
    qd: list[Any],
    qdd: list[Any],
    gravity: Vec = GRAVITY,
) -> Dynamics:
    """Recursive Newton-Euler with a moving pelvis: origin velocity v0 (unused by the torques
    but kept for a complete state), angular velocity w0, origin acceleration a0, angular
    acceleration alpha0; no external forces (see `contact_torques`)."""
    del v0  # the wrench does not depend on the base's linear velocity
    kin = forward_kinematics(ops, model, p0, r0, q)
    n = len(model.links)
    w: list[Vec] = [w0]
    al: list[Vec] = [alpha0]
    acc: list[Vec] = [a0]
    for i in range(1, n):
        link = model.links[i]
        j = link.parent
        if kin.p[i] is kin.p[j]:  # joints in one point
            acc.append(acc[j])
        else:
            r = sp.sub(kin.p[i], kin.p[j])
            acc.append(
                sp.add(acc[j], sp.add(sp.cross(al[j], r), sp.cross(w[j], sp.cross(w[j], r))))
            )
        zq = sp.scale(kin.z[i], qd[i - 1])
        w.append(sp.add(w[j], zq))
        al.append(sp.add(sp.add(al[j], sp.scale(kin.z[i], qdd[i - 1])), sp.cross(w[j], zq)))
    f: list[Vec] = []
    m: list[Vec] = []
    mass = 0.0
    com_sum: Vec = sp.ZERO
    for i, link in enumerate(model.links):
        c = sp.matvec_const(kin.R[i], link.com)
        if c is None:
            ac = acc[i]
        else:
            ac = sp.add(acc[i], sp.add(sp.cross(al[i], c), sp.cross(w[i], sp.cross(w[i], c))))
        force = sp.scale(sp.sub(ac, gravity), link.mass)
        iw = sp.inertia_world(kin.R[i], link.inertia, w[i])
        moment = sp.add(sp.inertia_world(kin.R[i], link.inertia, al[i]), sp.cross(w[i], iw))
        f.append(force)
        m.append(moment if c is None else sp.add(moment, sp.cross(c, force)))  # about p_i
        mass += link.mass
        pc = kin.p[i] if c is None else sp.add(kin.p[i], c)
        com_sum = sp.add(com_sum, sp.scale(pc, link.mass))
    tau: list[Any] = [0.0] * (n - 1)
    for i in range(n - 1, 0, -1):
        j = model.links[i].parent
        tau[i - 1] = sp.dot(kin.z[i], m[i])
        f[j] = sp.add(f[j], f[i])
        if kin.p[i] is kin.p[j]:
            m[j] = sp.add(m[j], m[i])
        else:
            m[j] = sp.add(m[j], sp.add(m[i], sp.cross(sp.sub(kin.p[i], kin.p[j]), f[i])))
    return Dynamics(
        R=kin.R,
        p=kin.p,
        z=kin.z,
        tau=tau,
        f0=f[0],
        n0=m[0],
        com=sp.scale(com_sum, 1.0 / mass),
    )


def contact_torques(
    model: BipedModel, dyn: Kinematics, link: int, force: Vec, point: Vec, moment: Vec
) -> dict[int, Any]:
    """Joint torques that a ground wrench on `link` (force at `point`, plus a pure moment)
    takes off the motors: J^T w along the chain from the pelvis, per joint index."""
    out = {}
    for j in model.chain(link):
        lever = sp.sub(point, dyn.p[j + 1])
        out[j] = sp.dot(dyn.z[j + 1], sp.add(moment, sp.cross(lever, force)))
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
