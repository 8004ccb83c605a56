"""Frames of a swarm run: `/<kind>/state` per control step and a top-down `/scene`.

The scene shows the object, the expanded boundary (locus of the robots' centres on standby),
robots with their heading, their projected images (where the commanded wheel speeds take them
`planning.horizon_steps` control steps ahead), obstacles, and the goal with its tolerance.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import shapely

from sim.core import foxglove as fg
from sim.core.frames import Frame, seconds_to_ns
from sim.core.transforms import to_world
from sim.kinds.swarm.diffdrive import DiffDrive

OBJECT_RGBA = fg.color(0.85, 0.25, 0.2)
BOUNDARY_RGBA = fg.color(0.2, 0.45, 0.95, 0.8)
ROBOT_RGBA = fg.color(0.15, 0.15, 0.2)
ACTIVE_RGBA = fg.color(0.1, 0.7, 0.3)
IMAGE_RGBA = fg.color(0.5, 0.5, 0.6, 0.25)
OBSTACLE_RGBA = fg.color(0.2, 0.7, 0.3)
GOAL_RGBA = fg.color(0.95, 0.6, 0.1)
HEADING_RGBA = fg.color(0.95, 0.95, 0.2)


def circle(c: np.ndarray, r: float, n: int = 32) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n
    return np.asarray(c)[None] + r * np.column_stack([np.cos(a), np.sin(a)])


def expanded_boundary(vertices: np.ndarray, offset: float) -> np.ndarray:
    """The outline offset outwards by `offset` (rounded corners), object frame."""
    ring = shapely.Polygon(vertices).buffer(offset, quad_segs=4).exterior
    return np.asarray(ring.coords)[:-1]


class SceneBuilder:
    """Turns mission records into frames, stamped from t0."""

    def __init__(
        self,
        state_topic: str,
        vertices: np.ndarray,
        drive: DiffDrive,
        margin: float,
        horizon_s: float,
        goal: tuple[np.ndarray, float] | None = None,
    ):
        self.state_topic = state_topic
        self.vertices = vertices
        self.drive = drive
        self.expanded = expanded_boundary(vertices, drive.radius + margin)
        self.horizon_s = horizon_s
        self.goal = goal

    def frames(self, records: list[dict[str, Any]], t0: float, index: int) -> list[Frame]:
        out: list[Frame] = []
        for rec in records:
            t = t0 + rec["t"]
            ns = seconds_to_ns(t)
            state = dict(rec)
            state["t"] = t
            state["solution"] = index
            out.append(Frame(self.state_topic, "cosim.SwarmState", ns, state))
            out.append(Frame("/scene", "foxglove.SceneUpdate", ns, self.scene(rec, ns)))
        return out

    def scene(self, rec: dict[str, Any], ns: int) -> dict[str, Any]:
        pose = np.asarray(rec["object"]["pose"], float)
        r = self.drive.radius
        robots, arrows, images = [], [], []
        for rb in rec["robots"]:
            x, y, th = rb["pose"]
            rgba = ACTIVE_RGBA if rb["active"] else ROBOT_RGBA
            robots.append(fg.sphere((x, y), r, rgba=rgba))
            arrows.append(
                fg.arrow(
                    (x, y),
                    (1.2 * r * math.cos(th), 1.2 * r * math.sin(th)),
                    rgba=HEADING_RGBA,
                    shaft_diameter=0.2 * r,
                )
            )
            v, _ = self.drive.body_speeds(*rb["wheel_speeds"])
            ahead = np.array([x, y]) + v * self.horizon_s * np.array([math.cos(th), math.sin(th)])
            images.append(fg.sphere(ahead, r, rgba=IMAGE_RGBA))
        entities = [
            fg.entity(
                "object",
                ns,
                lines=[
                    fg.line(
                        to_world(pose, self.vertices),
                        rgba=OBJECT_RGBA,
                        kind=fg.LINE_LOOP,
                        thickness=0.01,
                    )
                ],
            ),
            fg.entity(
                "expanded_boundary",
                ns,
                lines=[
                    fg.line(to_world(pose, self.expanded), rgba=BOUNDARY_RGBA, kind=fg.LINE_LOOP)
                ],
            ),
            fg.entity("robots", ns, spheres=robots, arrows=arrows),
            fg.entity("projected_images", ns, spheres=images),
            fg.entity(
                "obstacles",
                ns,
                spheres=[
                    fg.sphere(o["position"], o["radius"], rgba=OBSTACLE_RGBA)
                    for o in rec["obstacles"]
                ],
            ),
        ]
        if self.goal is not None:
            g, tol = self.goal
            entities.append(
                fg.entity(
                    "goal",
                    ns,
                    spheres=[fg.sphere(g, 0.03, rgba=GOAL_RGBA)],
                    lines=[fg.line(circle(g, tol), rgba=GOAL_RGBA, kind=fg.LINE_LOOP)],
                )
            )
        return fg.scene_update(entities)
