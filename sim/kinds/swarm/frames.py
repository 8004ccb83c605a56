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

# colours that read on a dark background and keep the kinds of things apart: the object red,
# robots blue (yellow while in the active pushing set), their projected images a faint blue,
# obstacles grey, the goal green
OBJECT_RGBA = fg.color(0.95, 0.3, 0.25)
BOUNDARY_RGBA = fg.color(0.6, 0.6, 0.65, 0.6)
ROBOT_RGBA = fg.color(0.35, 0.6, 1.0)
ACTIVE_RGBA = fg.color(1.0, 0.82, 0.15)
IMAGE_RGBA = fg.color(0.35, 0.6, 1.0, 0.3)
OBSTACLE_RGBA = fg.color(0.55, 0.55, 0.55)
GOAL_RGBA = fg.color(0.3, 0.85, 0.4)
GOAL_FILL_RGBA = fg.color(0.3, 0.85, 0.4, 0.15)
HEADING_RGBA = fg.color(0.95, 0.95, 0.95)
LABEL_RGBA = fg.color(0.85, 0.85, 0.85)
TRAIL_RGBA = fg.color(0.35, 0.6, 1.0, 0.55)
OBJECT_TRAIL_RGBA = fg.color(0.95, 0.3, 0.25, 0.55)
#: a trail keeps a point when it has moved this far from the last one, m
TRAIL_STEP = 0.02
#: trails are redrawn this often, s of simulated time (a line per robot from its start)
TRAIL_EVERY_S = 0.5
#: what the arena's markers mean (a panel beside the scene)
LEGEND = (
    ("red outline", "the object, and its path so far"),
    ("blue discs", "robots (white tick: heading; number: id); yellow: pushing"),
    ("blue lines", "each robot's trail so far"),
    ("faint blue discs", "where each robot will be at the end of the planning horizon"),
    ("grey outline / grey discs", "the expanded boundary the robots take places on / obstacles"),
    ("green circle", "the goal and its tolerance"),
)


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
        self._trails: dict[str, list[tuple[float, float]]] = {}  # robot id / object -> points
        self._trail_drawn: float | None = None  # record time of the last trail drawn

    def _trail_entity(self, rec: dict[str, Any], ns: int) -> list[dict[str, Any]]:
        """Each robot's and the object's path so far (points TRAIL_STEP apart), redrawn every
        TRAIL_EVERY_S; [] between redraws (the viewer keeps the last one)."""
        moving = {str(rb["id"]): rb["pose"][:2] for rb in rec["robots"]}
        moving["object"] = rec["object"]["pose"][:2]
        for key, (x, y) in moving.items():
            pts = self._trails.setdefault(key, [])
            if not pts or math.dist(pts[-1], (x, y)) >= TRAIL_STEP:
                pts.append((float(x), float(y)))
        t = float(rec.get("t", 0.0))
        if self._trail_drawn is not None and t - self._trail_drawn < TRAIL_EVERY_S - 1e-9:
            return []
        self._trail_drawn = t
        lines = [
            fg.line(
                [*pts, tuple(map(float, moving[key]))],
                rgba=OBJECT_TRAIL_RGBA if key == "object" else TRAIL_RGBA,
                thickness=0.008,
            )
            for key, pts in self._trails.items()
        ]
        return [fg.entity("trails", ns, lines=lines)]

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
        """The arena at one control step; entities in drawing order (robots last, on top), each
        named by a label beside it."""
        pose = np.asarray(rec["object"]["pose"], float)
        r = self.drive.radius
        robots, arrows, images, labels = [], [], [], []
        for rb in rec["robots"]:
            x, y, th = rb["pose"]
            rgba = ACTIVE_RGBA if rb["active"] else ROBOT_RGBA
            robots.append(fg.sphere((x, y), r, rgba=rgba))
            arrows.append(
                fg.arrow(
                    (x, y),
                    (1.4 * r * math.cos(th), 1.4 * r * math.sin(th)),
                    rgba=HEADING_RGBA,
                    shaft_diameter=0.25 * r,
                )
            )
            labels.append(fg.text((x + 1.7 * r, y + 0.6 * r), str(rb["id"]), rgba=rgba))
            v, _ = self.drive.body_speeds(*rb["wheel_speeds"])
            ahead = np.array([x, y]) + v * self.horizon_s * np.array([math.cos(th), math.sin(th)])
            images.append(fg.sphere(ahead, r, rgba=IMAGE_RGBA))
        entities = self._trail_entity(rec, ns)  # first: drawn under everything else
        if self.goal is not None:
            g, tol = self.goal
            entities.append(
                fg.entity(
                    "goal",
                    ns,
                    spheres=[
                        fg.sphere(g, tol, rgba=GOAL_FILL_RGBA),
                        fg.sphere(g, 0.03, rgba=GOAL_RGBA),
                    ],
                    lines=[
                        fg.line(circle(g, tol), rgba=GOAL_RGBA, kind=fg.LINE_LOOP, thickness=0.01)
                    ],
                    texts=[fg.text((g[0], g[1] - tol), "goal", rgba=GOAL_RGBA)],
                )
            )
        obstacles = rec["obstacles"]
        entities += [
            fg.entity(
                "obstacles",
                ns,
                spheres=[
                    fg.sphere(o["position"], o["radius"], rgba=OBSTACLE_RGBA) for o in obstacles
                ],
                texts=[
                    fg.text(
                        (o["position"][0], o["position"][1] - o["radius"]),
                        "obstacle",
                        rgba=OBSTACLE_RGBA,
                    )
                    for o in obstacles
                ],
            ),
            fg.entity(
                "expanded_boundary",
                ns,
                lines=[
                    fg.line(to_world(pose, self.expanded), rgba=BOUNDARY_RGBA, kind=fg.LINE_LOOP)
                ],
            ),
            fg.entity("projected_images", ns, spheres=images),
            fg.entity(
                "object",
                ns,
                lines=[
                    fg.line(
                        to_world(pose, self.vertices),
                        rgba=OBJECT_RGBA,
                        kind=fg.LINE_LOOP,
                        thickness=0.015,
                    )
                ],
                texts=[fg.text(pose[:2], "object", rgba=OBJECT_RGBA)],
            ),
            fg.entity("robots", ns, spheres=robots, arrows=arrows, texts=labels),
        ]
        return fg.scene_update(entities)
