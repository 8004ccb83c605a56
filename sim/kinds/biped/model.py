"""The one description of the 14-DOF biped tree: links, joint axes, offsets, masses, inertias.

Both the CasADi/numpy dynamics (`sim.kinds.biped.dynamics`) and the Exudyn KinematicTree
(`sim.kinds.biped.exudyn_model`) are built from `BipedModel`, so they cannot disagree.

Link 0 is the pelvis (the floating base; its origin midway between the hip joints). Links 1..14
each carry one revolute joint, numbered as the joint vector q:

    0..5   left  hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll
    6..11  right hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll
    12, 13 torso pitch, torso roll (the waist)

The two extra DOF are the waist (torso pitch and roll), not arms: the torso is the heaviest
link, so the waist is where the upper body's lean is set (slopes) and held.
At q = 0 every link frame is parallel to the pelvis frame (x forward, y left, z up). The right
leg's yaw and roll axes point the other way (-z, -x), so that the mirror image of a left-leg
motion has the same joint angles: theta_right(t) = theta_left(t - t_c) holds number for number.
Positive pitch turns the leg backwards (knee bend > 0, hip flexion < 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kinds.biped.config import BipedConfig

JOINTS = (
    "l_hip_yaw",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_yaw",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
    "torso_pitch",
    "torso_roll",
)
N_JOINTS = len(JOINTS)
LEFT = tuple(range(6))
RIGHT = tuple(range(6, 12))
LEFT_FOOT_LINK = 6  # link index (= joint index + 1)
RIGHT_FOOT_LINK = 12
TORSO_LINK = 14
#: joint-limit names in `config.JointLimits` per joint
LIMIT_NAMES = (
    "hip_yaw",
    "hip_roll",
    "hip_pitch",
    "knee",
    "ankle_pitch",
    "ankle_roll",
) * 2 + ("torso_pitch", "torso_roll")


def box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal moments of a uniform box (kg m^2)."""
    a, b, c = size
    return (
        mass * (b * b + c * c) / 12.0,
        mass * (a * a + c * c) / 12.0,
        mass * (a * a + b * b) / 12.0,
    )


@dataclass(frozen=True)
class Link:
    """One link of the tree: its joint (axis index 0/1/2 = x/y/z and sign), where the joint
    sits in the parent's frame, and the link's mass, centre of mass and inertia (own frame)."""

    name: str
    parent: int
    axis: int
    sign: float
    offset: tuple[float, float, float]
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    size: tuple[float, float, float]  # drawing box about the COM, m


@dataclass(frozen=True)
class BipedModel:
    links: tuple[Link, ...]
    thigh: float
    shank: float
    ankle_height: float
    hip_width: float
    l_af: float
    l_ab: float
    l_fw: float
    knee_min: float
    limits: np.ndarray  # (14, 2) rad

    @property
    def mass(self) -> float:
        return float(sum(link.mass for link in self.links))

    @property
    def reach(self) -> float:
        """Hip-to-ankle distance at the least knee bend, m."""
        a, b = self.thigh, self.shank
        return float(np.sqrt(a * a + b * b + 2 * a * b * np.cos(self.knee_min)))

    def sole_corners(self) -> np.ndarray:
        """The sole's corners in the foot (ankle-roll link) frame, (4, 3): toe-left, toe-right,
        heel-right, heel-left."""
        z = -self.ankle_height
        w = 0.5 * self.l_fw
        return np.array(
            [[self.l_af, w, z], [self.l_af, -w, z], [-self.l_ab, -w, z], [-self.l_ab, w, z]]
        )

    def chain(self, link: int) -> list[int]:
        """Joint indices from the pelvis to `link` (inclusive)."""
        out = []
        while link > 0:
            out.append(link - 1)
            link = self.links[link].parent
        return out[::-1]


def build_model(config: BipedConfig) -> BipedModel:
    """The tree of a scenario's robot."""
    r = config.robot
    m_motor = r.motor_mass
    tiny = box_inertia(m_motor, (0.04, 0.04, 0.04))
    w2 = 0.5 * r.hip_width
    f = r.foot
    foot_size = (f.l_af + f.l_ab, f.l_fw, r.ankle_height)
    foot_com = (0.5 * (f.l_af - f.l_ab), 0.0, -0.5 * r.ankle_height)
    thigh_size = (0.08, 0.08, r.thigh_length)
    shank_size = (0.07, 0.07, r.shank_length)
    pelvis_size = (0.12, r.hip_width + 0.06, r.waist_height)
    torso_size = (0.14, r.hip_width + 0.08, r.torso_length)

    def inertia(link_cfg, size) -> tuple[float, float, float]:
        return (
            tuple(link_cfg.inertia)
            if link_cfg.inertia is not None
            else box_inertia(link_cfg.mass, size)
        )

    links = [
        Link(
            "pelvis",
            -1,
            2,
            1.0,
            (0.0, 0.0, 0.0),
            r.pelvis.mass,
            (0.0, 0.0, 0.5 * r.waist_height),
            inertia(r.pelvis, pelvis_size),
            pelvis_size,
        )
    ]
    for side, sgn in (("l", 1.0), ("r", -1.0)):
        base = len(links)
        links += [
            Link(
                f"{side}_hip_yaw",
                0,
                2,
                sgn,
                (0.0, sgn * w2, 0.0),
                m_motor,
                (0, 0, 0),
                tiny,
                (0.04, 0.04, 0.04),
            ),
            Link(
                f"{side}_hip_roll",
                base,
                0,
                sgn,
                (0.0, 0.0, 0.0),
                m_motor,
                (0, 0, 0),
                tiny,
                (0.04, 0.04, 0.04),
            ),
            Link(
                f"{side}_thigh",
                base + 1,
                1,
                1.0,
                (0.0, 0.0, 0.0),
                r.thigh.mass,
                (0.0, 0.0, -0.5 * r.thigh_length),
                inertia(r.thigh, thigh_size),
                thigh_size,
            ),
            Link(
                f"{side}_shank",
                base + 2,
                1,
                1.0,
                (0.0, 0.0, -r.thigh_length),
                r.shank.mass,
                (0.0, 0.0, -0.5 * r.shank_length),
                inertia(r.shank, shank_size),
                shank_size,
            ),
            Link(
                f"{side}_ankle_pitch",
                base + 3,
                1,
                1.0,
                (0.0, 0.0, -r.shank_length),
                m_motor,
                (0, 0, 0),
                tiny,
                (0.04, 0.04, 0.04),
            ),
            Link(
                f"{side}_foot",
                base + 4,
                0,
                sgn,
                (0.0, 0.0, 0.0),
                f.mass,
                foot_com,
                tuple(f.inertia) if f.inertia is not None else box_inertia(f.mass, foot_size),
                foot_size,
            ),
        ]
    links += [
        Link(
            "torso_pitch",
            0,
            1,
            1.0,
            (0.0, 0.0, r.waist_height),
            m_motor,
            (0, 0, 0),
            tiny,
            (0.04, 0.04, 0.04),
        ),
        Link(
            "torso",
            13,
            0,
            1.0,
            (0.0, 0.0, 0.0),
            r.torso.mass,
            (0.0, 0.0, 0.5 * r.torso_length),
            inertia(r.torso, torso_size),
            torso_size,
        ),
    ]
    lim = config.limits
    limits = np.array([getattr(lim, name) for name in LIMIT_NAMES], dtype=float)
    return BipedModel(
        links=tuple(links),
        thigh=r.thigh_length,
        shank=r.shank_length,
        ankle_height=r.ankle_height,
        hip_width=r.hip_width,
        l_af=f.l_af,
        l_ab=f.l_ab,
        l_fw=f.l_fw,
        knee_min=r.knee_min,
        limits=limits,
    )
