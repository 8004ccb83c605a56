"""The 3D scene view's eye and the panel beside the scene, from the kind's `/views` frame.

Rerun's default eye frames everything drawn: a rover is a few pixels on its terrain, a biped a
speck beside its ground. The kind names the entity to follow and how much scene to show
(`Views.camera`); this module watches that entity's world position as frames arrive and sets
the view's eye behind its motion, tracking it (`EyeControls3D.tracking_entity` keeps the
eye's offset from the entity as it moves). Entities the kind hides (`Views.hidden`) start
hidden; its marker legend (`Views.legend`) is a text panel under the scene. Nothing here
names a kind.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bridge import rerun_map as rmap
from sim.core.transforms import quat_rotate

#: Rerun's vertical field of view of the 3D eye, rad (`Eye::DEFAULT_FOV_Y`)
FOV_Y = math.radians(55.0)
#: entity path of the legend's text document
LEGEND_PATH = "legend"
#: the primitive lists of a Foxglove SceneEntity (the sink draws each at `<entity>/<kind>`)
KINDS = ("lines", "arrows", "spheres", "cubes", "cylinders", "texts")
_Pose = tuple[tuple[float, float, float], tuple[float, float, float, float]]


@dataclass(frozen=True)
class CameraSpec:
    """`Views.camera` as read from the /views frame."""

    follow: str
    span: float
    azimuth: float = 30.0
    elevation: float = 30.0

    @classmethod
    def parse(cls, data: Mapping[str, Any] | None) -> CameraSpec | None:
        if not data or not data.get("follow") or not float(data.get("span") or 0.0) > 0.0:
            return None
        return cls(
            str(data["follow"]),
            float(data["span"]),
            float(data.get("azimuth", 30.0)),
            float(data.get("elevation", 30.0)),
        )


def centre(prims_by_kind: Mapping[str, Sequence[Mapping[str, Any]]]) -> np.ndarray | None:
    """Centre of the bounding box of an entity's primitives, in the entity's frame."""
    pts: list[np.ndarray] = []
    for kind, prims in prims_by_kind.items():
        if not prims:
            continue
        if kind == "lines":
            pts += rmap.line_strips(prims, 3)[0]
        elif kind == "cubes":
            pts.append(rmap.boxes(prims)[0])
        elif kind in ("spheres", "texts"):
            pts.append(rmap.spheres(prims, 3)[0] if kind == "spheres" else rmap.texts(prims, 3)[0])
        elif kind in ("cylinders", "arrows"):
            pts.append(
                rmap.cylinders(prims)[0] if kind == "cylinders" else rmap.arrows(prims, 3)[0]
            )
    pts = [p for p in pts if len(p)]
    if not pts:
        return None
    xyz = np.vstack(pts)
    return 0.5 * (xyz.min(axis=0) + xyz.max(axis=0))


def eye_offset(spec: CameraSpec, heading: np.ndarray) -> np.ndarray:
    """Eye position minus look target: behind `heading` (xy), turned `azimuth` to its left,
    `elevation` above, at the distance where `span` m fills the view's height."""
    h = np.asarray(heading, float)[:2]
    norm = float(np.hypot(*h))
    h = h / norm if norm > 1e-6 else np.array([1.0, 0.0])
    back = math.atan2(-h[1], -h[0]) - math.radians(spec.azimuth)
    distance = 0.5 * spec.span / math.tan(0.5 * FOV_Y)
    el = math.radians(spec.elevation)
    flat = distance * math.cos(el)
    return np.array([flat * math.cos(back), flat * math.sin(back), distance * math.sin(el)])


class SceneCamera:
    """Follows the kind's robot through the scene frames; gives the 3D view's eye, the
    entities hidden when it opens and the legend panel."""

    def __init__(self) -> None:
        self.spec: CameraSpec | None = None
        self.hidden: set[str] = set()
        self.legend: list[tuple[str, str]] = []
        self._poses: dict[str, _Pose] = {}  # frame entity path -> latest pose in its parent
        self._target: str | None = None  # entity path (with its primitive kind) to track
        self.first: np.ndarray | None = None  # world centre of the followed entity, first seen
        self.last: np.ndarray | None = None  # ... and last seen
        self._hidden_paths: set[str] = set()

    def views(self, data: Mapping[str, Any]) -> None:
        self.spec = CameraSpec.parse(data.get("camera"))
        self.hidden = {str(h) for h in data.get("hidden") or []}
        self.legend = [(str(a), str(b)) for a, b in data.get("legend") or []]

    def transform(self, frame_path: str, translation: Sequence[float], rotation: Sequence[float]):
        """The latest pose of a frame entity (`world/<frame>...`) in its parent."""
        self._poses[frame_path] = (tuple(translation), tuple(rotation))  # type: ignore[assignment]

    def _to_world(self, frame_path: str, point: np.ndarray) -> np.ndarray:
        """`point` in the frame at `frame_path`, in world coordinates (through each parent)."""
        p = np.asarray(point, float)
        parts = frame_path.split("/")
        for k in range(len(parts), 1, -1):
            pose = self._poses.get("/".join(parts[:k]))
            if pose is not None:
                p = np.asarray(quat_rotate(pose[1], p), float) + np.asarray(pose[0], float)
        return p

    def entity(
        self, entity_id: str, base: str, prims_by_kind: Mapping[str, Sequence[Mapping[str, Any]]]
    ) -> None:
        """An entity of a scene frame at `base` (`<frame path>/<id>`), with its primitive
        lists by kind (other keys of a SceneEntity are ignored)."""
        if entity_id in self.hidden:
            self._hidden_paths.add(base)
        if self.spec is None or entity_id != self.spec.follow:
            return
        prims = {k: prims_by_kind.get(k) or [] for k in KINDS}
        local = centre(prims)
        if local is None:
            return
        if self._target is None:
            kind = next(k for k in KINDS if prims[k])
            self._target = f"{base}/{kind}"
        at = self._to_world(base.rsplit("/", 1)[0], local)
        if self.first is None:
            self.first = at
        self.last = at

    def eye(self) -> rrb.EyeControls3D | None:
        """The eye behind the robot's motion, tracking it; None without a robot seen."""
        if self.spec is None or self.first is None or self.last is None:
            return None
        target = self.first
        position = target + eye_offset(self.spec, self.last - self.first)
        return rrb.EyeControls3D(
            position=position.tolist(),
            look_target=target.tolist(),
            eye_up=[0.0, 0.0, 1.0],
            tracking_entity=self._target,
        )

    def overrides(self) -> dict[str, rrb.EntityBehavior]:
        """The hidden entities, each invisible (with what it draws) when the view opens."""
        return {path: rrb.EntityBehavior(visible=False) for path in sorted(self._hidden_paths)}

    def log_legend(self, rec: rr.RecordingStream) -> bool:
        """The legend as a static markdown document; False when the kind gave none."""
        if not self.legend:
            return False
        lines = [f"- **{look}**: {meaning}" for look, meaning in self.legend]
        rec.log(
            LEGEND_PATH,
            rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        return True

    def scene_3d(self) -> rrb.View:
        """The 3D scene view: the eye on the robot, hidden entities hidden."""
        return rrb.Spatial3DView(
            origin="/",
            contents="world/**",
            name="scene",
            eye_controls=self.eye(),
            overrides=self.overrides() or None,  # type: ignore[arg-type]
        )

    def with_legend(
        self, scene: rrb.View, log: rrb.View | None, log_share: float
    ) -> tuple[rrb.View | rrb.Container, rrb.View | rrb.Container | None, float]:
        """(scene, log, the log row's height share) with the kind's legend, if it gave one:
        beside the log (its table seldom fills the row), or under the scene."""
        if not self.legend:
            return scene, log, log_share
        legend = rrb.TextDocumentView(origin=LEGEND_PATH, name="legend")
        share = 0.4 + 0.22 * len(self.legend)  # of the scene's 5
        if log is None:
            return rrb.Vertical(scene, legend, row_shares=[5, share]), None, log_share
        return scene, rrb.Horizontal(log, legend, column_shares=[3, 2]), max(log_share, share)
