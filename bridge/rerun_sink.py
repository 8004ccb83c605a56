"""Rerun .rrd view of a run: scene in 2D, objective plots, Pareto front, state time series."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bridge import rerun_map as rmap
from sim.core.frames import Frame, Timeline

_Y_UP = rr.Transform3D(scale=[1.0, -1.0, 1.0])  # Rerun's 2D views draw y down
_LOG_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}
_PARETO_RADIUS = rr.Radius.ui_points(3.0)
_TEXT_RADIUS = rr.Radius.ui_points(2.0)
_CUBE_RADIUS = rr.Radius.ui_points(1.0)
_KINDS = ("lines", "arrows", "spheres", "cubes", "cylinders", "texts")
_STAGE_COLOURS = {"ga": (40, 110, 200), "refined": (210, 40, 40)}


def _time_column(timeline: Timeline, times: list[int]) -> rr.TimeColumn:
    if timeline == "generation":
        return rr.TimeColumn("generation", sequence=np.asarray(times, dtype=np.int64))
    return rr.TimeColumn("sim_time", duration=np.asarray(times, dtype="timedelta64[ns]"))


class _Rows:
    """Rows of one entity path's primitives, sent as columns (one `send_columns` per flush).
    The archetype (2D or 3D) is chosen when they are sent, once the scene's kind is known."""

    def __init__(self, kind: str, timeline: Timeline) -> None:
        self.kind = kind
        self.timeline = timeline
        self.last: list = []
        self.clear()

    def clear(self) -> None:
        self.times: list[int] = []
        self.prims: list[list] = []

    def add(self, t: int, prims: list) -> None:
        self.last = prims
        self.times.append(t)
        self.prims.append(prims)

    def columns(self, dims: int) -> Any:
        rows = [_fields(self.kind, prims, dims) for prims in self.prims]
        archetype, lengths_of = _ARCHETYPES[(self.kind, dims)]
        out: dict[str, Any] = {}
        for name in rows[0] if rows else ():
            values = [row[name] for row in rows]
            if name in ("strips", "labels"):
                out[name] = [item for row in values for item in row]
            else:
                out[name] = np.concatenate(values)
        lengths = [len(row[lengths_of]) for row in rows]
        return archetype.columns(**out).partition(lengths)


#: (primitive kind, dims) -> (archetype, the field whose length is the row's instance count)
_ARCHETYPES: dict[tuple[str, int], tuple[Any, str]] = {
    ("lines", 2): (rr.LineStrips2D, "colors"),
    ("cubes", 2): (rr.LineStrips2D, "colors"),
    ("arrows", 2): (rr.Arrows2D, "colors"),
    ("spheres", 2): (rr.Points2D, "colors"),
    ("cylinders", 2): (rr.Points2D, "colors"),
    ("texts", 2): (rr.Points2D, "colors"),
    ("lines", 3): (rr.LineStrips3D, "colors"),
    ("cubes", 3): (rr.Boxes3D, "colors"),
    ("arrows", 3): (rr.Arrows3D, "colors"),
    ("spheres", 3): (rr.Ellipsoids3D, "colors"),
    ("cylinders", 3): (rr.Cylinders3D, "colors"),
    ("texts", 3): (rr.Points3D, "colors"),
}


def _colors(colors: list[tuple]) -> np.ndarray:
    return np.array(colors, dtype=np.uint8).reshape(-1, 4)


def _radii(radii: list[float]) -> np.ndarray:
    return np.array(radii, dtype=np.float32)


def _fields(kind: str, prims: list[dict[str, Any]], dims: int) -> dict[str, Any]:
    """Component arrays of one row; every array has one entry per instance."""
    if kind == "lines":
        strips, colors, radii = rmap.line_strips(prims, dims)
        return {"strips": strips, "colors": _colors(colors), "radii": _radii(radii)}
    if kind == "arrows":
        origins, vectors, colors, radii = rmap.arrows(prims, dims)
        return {
            "origins": origins,
            "vectors": vectors,
            "colors": _colors(colors),
            "radii": _radii(radii),
        }
    if kind == "spheres" and dims == 3:
        centers, radii, colors = rmap.spheres(prims, 3)
        return {
            "centers": centers,
            "half_sizes": np.repeat(np.asarray(radii, float)[:, None], 3, axis=1),
            "colors": _colors(colors),
            "fill_mode": ["solid"] * len(radii),
        }
    if kind == "spheres" or (kind == "cylinders" and dims == 2):
        centers, radii, colors = rmap.spheres(prims, dims)
        return {"positions": centers, "radii": _radii(radii), "colors": _colors(colors)}
    if kind == "cubes" and dims == 3:
        centers, halves, quats, colors = rmap.boxes(prims)
        return {
            "centers": centers,
            "half_sizes": halves,
            "quaternions": quats,
            "colors": _colors(colors),
            "fill_mode": ["solid"] * len(colors),
        }
    if kind == "cubes":
        strips, colors = rmap.cubes(prims)
        radii = [float(_CUBE_RADIUS)] * len(strips)
        return {"strips": strips, "colors": _colors(colors), "radii": _radii(radii)}
    if kind == "cylinders":
        centers, lengths, radii, quats, colors = rmap.cylinders(prims)
        return {
            "centers": centers,
            "lengths": lengths.astype(np.float32),
            "radii": radii.astype(np.float32),
            "quaternions": quats,
            "colors": _colors(colors),
            "fill_mode": ["solid"] * len(colors),
        }
    positions, labels, colors = rmap.texts(prims, dims)
    radii = [float(_TEXT_RADIUS)] * len(labels)
    return {
        "positions": positions,
        "labels": labels,
        "colors": _colors(colors),
        "radii": _radii(radii),
    }


def _plot_view(plot: dict[str, Any]) -> rrb.TimeSeriesView:
    """A time-series view of a kind's plot, its origin the longest path the contents share
    before any wildcard (so series are named from there)."""
    contents = [str(c).strip("/") for c in plot["contents"]]
    fixed = [c.split("*", 1)[0].rstrip("/").split("/") for c in contents]
    origin = []
    for parts in zip(*fixed, strict=False):
        if len(set(parts)) != 1:
            break
        origin.append(parts[0])
    root = "/".join(origin)
    if len(contents) == 1 and contents[0] == root:
        return rrb.TimeSeriesView(origin=root, name=plot["name"])
    rel = ["$origin" + c[len(root) :] for c in contents]
    return rrb.TimeSeriesView(origin=root or "/", contents=rel, name=plot["name"])


class RerunSink:
    """Maps frames to Rerun archetypes, by schema, into one recording saved to `path`.

    Scalars (objective bests, generic state leaves) and scene geometry are buffered and sent
    as columns (`send_columns`, ~100x faster than one `log` per row) when `max_pending` rows
    are waiting and at `close()`; a scene row equal to the previous one at its path is
    skipped. The blueprint is sent at `close()`, once the topics are known. The .rrd is not
    crash-safe (a truncated one cannot be read back): it is a view, the MCAP is the record.

    `target`, when given, connects the recording instead of saving it to `path` (which then
    only names the sink in messages), e.g. `lambda rec: rec.connect_grpc(url)` or
    `lambda rec: rec.spawn()` for a live viewer (`tools/viewer.py`).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        recording_id: str,
        application_id: str = "cosim",
        max_pending: int = 200_000,
        target: Callable[[rr.RecordingStream], None] | None = None,
    ) -> None:
        self.path = Path(path)
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self.rec.set_log_time_enabled(False)
        if target is None:
            self.rec.save(self.path)
        else:
            target(self.rec)
        self.rec.log("optim/pareto", _Y_UP, static=True)
        self._handlers: dict[str, Callable[[Frame], None]] = {
            "foxglove.SceneUpdate": self._scene,
            "foxglove.Log": self._log,
            "foxglove.PosesInFrame": self._poses,
            "foxglove.FrameTransforms": self._transforms,
            "cosim.Generation": self._generation,
            "cosim.Solutions": self._solutions,
            "cosim.Views": self._views,
        }
        self._pending: dict[str, tuple[Timeline, list[int], list[float]]] = {}
        self._n_pending = 0
        self._max_pending = max_pending
        self._rows: dict[str, _Rows] = {}  # geometry not yet sent, by entity path
        self._scene_paths: dict[str, set[str]] = {}  # topic -> entity paths it drew
        self._series_roots: dict[str, Timeline] = {}
        self._plots: list[dict[str, Any]] = []  # the kind's own plots (its /views frame)
        self._dims: int | None = None  # 2 (planar, y up) or 3; fixed at the first scene flush
        self._frame_parent: dict[str, str] = {}  # frame id -> parent frame id (FrameTransforms)
        self._tf: dict[str, list] = {}  # entity path -> [(t, translation, quaternion)] to send
        self._meshes: list[tuple[str, Timeline, int, list]] = []  # triangle rows to send
        self._timelines: set[Timeline] = set()
        self._last_front: np.ndarray | None = None
        self._fronts: list[tuple[int, np.ndarray]] = []  # (generation, front) not yet sent
        self._objective_names: list[str] = []
        self._has_world = False
        self._has_log = False
        self._scene_kind = "2d"
        self._last_mesh: dict[str, list] = {}
        self._closed = False
        self.frames_written = 0

    # -- writing ----------------------------------------------------------------------------

    def write(self, frame: Frame) -> None:
        if self._closed:
            raise ValueError(f"RerunSink {self.path} is closed")
        self._timelines.add(frame.timeline)
        self._handlers.get(frame.schema, self._generic)(frame)
        self.frames_written += 1

    def _set_time(self, frame: Frame) -> None:
        self._set_time_of(frame.timeline, frame.log_time_ns)

    def _set_time_of(self, timeline: Timeline, t: int) -> None:
        # Time is stateful per thread: reset so a generation frame does not carry a stale
        # sim_time (or the other way round).
        self.rec.reset_time()
        if timeline == "generation":
            self.rec.set_time("generation", sequence=t)
        else:
            self.rec.set_time("sim_time", duration=np.timedelta64(t, "ns"))

    def _scene_dims(self) -> int:
        """2 or 3, from the kind's /views frame (2 without one); fixed once decided, and a 2D
        scene is drawn y up."""
        if self._dims is None:
            self._dims = 3 if self._scene_kind == "3d" else 2
            if self._dims == 2:
                self.rec.log("world", _Y_UP, static=True)
        return self._dims

    def _scalar(self, path: str, timeline: Timeline, t: int, value: float) -> None:
        entry = self._pending.get(path)
        if entry is None:
            entry = self._pending[path] = (timeline, [], [])
        entry[1].append(t)
        entry[2].append(value)
        self._n_pending += 1
        if self._n_pending >= self._max_pending:
            self._flush_pending()

    def flush(self) -> None:
        """Send what is buffered now (a live viewer shows it); `close()` does this too."""
        self._flush_pending()

    def _flush_pending(self) -> None:
        if self._fronts:
            times = [t for t, _ in self._fronts]
            points = np.concatenate([f for _, f in self._fronts])
            self.rec.send_columns(
                "optim/pareto",
                indexes=[_time_column("generation", times)],
                columns=rr.Points2D.columns(
                    positions=points, radii=np.full(len(points), _PARETO_RADIUS, np.float32)
                ).partition([len(f) for _, f in self._fronts]),
            )
            self._fronts.clear()
        dims = self._scene_dims()
        for path, rows in self._rows.items():
            if rows.times:
                self.rec.send_columns(
                    path,
                    indexes=[_time_column(rows.timeline, rows.times)],
                    columns=rows.columns(dims),
                )
                rows.clear()
        for path, timeline, t, prims in self._meshes:
            self._set_time_of(timeline, t)
            positions, triangles, colors = rmap.mesh(prims)
            if dims == 3 and len(triangles):
                self.rec.log(
                    path,
                    rr.Mesh3D(
                        vertex_positions=positions, triangle_indices=triangles, vertex_colors=colors
                    ),
                )
            elif dims == 3:
                self.rec.log(path, rr.Clear(recursive=False))
        self._meshes.clear()
        for path, rows in self._tf.items():
            if rows:
                self.rec.send_columns(
                    path,
                    indexes=[_time_column(rows[0][0], [r[1] for r in rows])],
                    columns=rr.Transform3D.columns(
                        translation=np.array([r[2] for r in rows], float),
                        quaternion=np.array([r[3] for r in rows], float),
                    ),
                )
                rows.clear()
        for path, (timeline, times, values) in self._pending.items():
            if times:
                self.rec.send_columns(
                    path,
                    indexes=[_time_column(timeline, times)],
                    columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64)),
                )
        self._pending.clear()
        self._n_pending = 0

    def _scene(self, frame: Frame) -> None:
        drawn = self._scene_paths.setdefault(frame.topic, set())
        t = frame.log_time_ns
        for deletion in frame.data.get("deletions") or []:
            if deletion.get("type") == 1:  # ALL entities of this topic
                doomed = set(drawn)
            else:
                doomed = {p for p in drawn if p.rsplit("/", 1)[-1] == deletion.get("id", "")}
            for base in doomed:  # an empty row hides every kind that entity had drawn
                for kind in _KINDS:
                    self._geometry(f"{base}/{kind}", kind, frame.timeline, t, [])
                self._triangles(f"{base}/triangles", frame.timeline, t, [])
                drawn.discard(base)
        for entity in frame.data.get("entities") or []:
            base = (
                f"{self._frame_path(str(entity.get('frame_id') or 'world'))}/{entity.get('id', '')}"
            )
            drawn.add(base)
            self._has_world = True
            for kind in _KINDS:
                prims = entity.get(kind) or []
                self._geometry(f"{base}/{kind}", kind, frame.timeline, t, prims)
            self._triangles(f"{base}/triangles", frame.timeline, t, entity.get("triangles") or [])

    def _frame_path(self, frame_id: str) -> str:
        """Entity path of a Foxglove frame: `world`, or its chain of parents below `world`
        (known from FrameTransforms), so geometry in a frame moves with it."""
        parts = []
        seen = set()
        while frame_id and frame_id != "world" and frame_id not in seen:
            seen.add(frame_id)
            parts.append(frame_id)
            frame_id = self._frame_parent.get(frame_id, "world")
        return "/".join(["world", *reversed(parts)])

    def _transforms(self, frame: Frame) -> None:
        """FrameTransforms: the pose of each child frame in its parent, as Transform3D rows."""
        self._has_world = True
        for tf in frame.data.get("transforms") or []:
            parent, child, translation, rotation = rmap.transform(tf)
            if not child or child == "world":
                continue
            self._frame_parent[child] = parent or "world"
            rows = self._tf.setdefault(self._frame_path(child), [])
            rows.append((frame.timeline, frame.log_time_ns, translation, rotation))
            self._n_pending += 1
        if self._n_pending >= self._max_pending:
            self._flush_pending()

    def _triangles(self, path: str, timeline: Timeline, t: int, prims: list) -> None:
        """Triangle lists (a terrain mesh) are logged one row at a time, and only when they
        change (a mesh is large and rarely moves)."""
        last = self._last_mesh.get(path)
        if (last is None and not prims) or last == prims:
            return
        self._last_mesh[path] = prims
        self._meshes.append((path, timeline, t, prims))

    def _geometry(self, path: str, kind: str, timeline: Timeline, t: int, prims: list) -> None:
        """Buffer one row of `kind` primitives at `path`, unless it repeats the last one."""
        rows = self._rows.get(path)
        if rows is None:
            if not prims:
                return  # nothing drawn there yet, nothing to hide
            rows = self._rows[path] = _Rows(kind, timeline)
            if kind == "texts":
                self.rec.log(path, rr.Points2D.from_fields(show_labels=True), static=True)
        if rows.last == prims:
            return
        rows.add(t, prims)
        self._n_pending += 1
        if self._n_pending >= self._max_pending:
            self._flush_pending()

    def _poses(self, frame: Frame) -> None:
        self._set_time(frame)
        self._has_world = True
        path = f"world/{frame.topic.strip('/')}"
        dims = self._scene_dims()
        points = rmap.poses_xy(frame.data.get("poses") or [], dims)
        self.rec.log(path, rr.Points2D(points) if dims == 2 else rr.Points3D(points))

    def _log(self, frame: Frame) -> None:
        self._set_time(frame)
        self._has_log = True
        level = _LOG_LEVELS.get(frame.data.get("level", 2), "INFO")
        text = str(frame.data.get("message", ""))
        self.rec.log(frame.topic.strip("/"), rr.TextLog(text, level=level))

    def _generation(self, frame: Frame) -> None:
        data = frame.data
        names = [str(n) for n in data.get("objectives") or []]
        self._objective_names = names or self._objective_names
        front = np.asarray(data.get("front") or [], dtype=np.float64)
        if front.ndim == 2 and front.shape[1] >= 2:
            self._last_front = front[:, :2]
            self._fronts.append((frame.log_time_ns, self._last_front))
            self._n_pending += len(front)
        for name, value in (data.get("best") or {}).items():
            if isinstance(value, int | float):
                path = f"optim/objectives/{name}"
                self._scalar(path, "generation", frame.log_time_ns, float(value))
        # always present, so the generation timeline exists before anything is feasible
        for key in ("feasible", "cv_min", "hypervolume"):
            value = data.get(key)
            if isinstance(value, int | float) and math.isfinite(value):
                self._scalar(f"optim/{key}", "generation", frame.log_time_ns, float(value))

    def _solutions(self, frame: Frame) -> None:
        """A stage's solutions as labelled points in the Pareto plane (first two objectives),
        static so they stay visible on both timelines; the full records live in the MCAP."""
        stage = str(frame.data.get("stage", "solutions"))
        points, labels = [], []
        for i, sol in enumerate(frame.data.get("solutions") or []):
            values = list((sol.get("objectives") or {}).values())[:2]
            if len(values) == 2 and all(isinstance(v, int | float) for v in values):
                points.append(values)
                labels.append(f"{stage} {i}")
        if not points:
            return
        path = f"optim/solutions/{stage}"
        colour = _STAGE_COLOURS.get(stage, (120, 120, 120))
        self.rec.log(path, _Y_UP, static=True)
        self.rec.log(
            path,
            rr.Points2D(points, radii=_PARETO_RADIUS, colors=colour, labels=labels),
            static=True,
        )

    def _views(self, frame: Frame) -> None:
        """The kind's presentation hints: its own plots (and, later, the scene's kind)."""
        self._plots = [p for p in frame.data.get("plots") or [] if p.get("contents")]
        if self._dims is None and frame.data.get("scene") in ("2d", "3d"):
            self._scene_kind = frame.data["scene"]

    def _generic(self, frame: Frame) -> None:
        root = frame.topic.strip("/")
        self._series_roots.setdefault(root, frame.timeline)
        for leaf, value in rmap.numeric_leaves(frame.data):
            self._scalar(f"{root}/{leaf}", frame.timeline, frame.log_time_ns, value)

    # -- closing ----------------------------------------------------------------------------

    def blueprint(self) -> rrb.Blueprint:
        """Scene left; state, objective and Pareto plots right; on the timeline that has data."""
        sim_views: list[rrb.View] = []
        optim_views: list[rrb.View] = []
        if self._objective_names:
            name = "objectives (generation)"
            optim_views.append(rrb.TimeSeriesView(origin="optim/objectives", name=name))
        if self._last_front is not None:
            pareto = " vs ".join(self._objective_names[:2]) or "objective 1 vs 2"
            optim_views.append(
                rrb.Spatial2DView(
                    origin="/",
                    contents=["optim/pareto", "optim/pareto_final", "optim/solutions/**"],
                    name=f"Pareto front: {pareto}",
                )
            )
        for plot in self._plots:
            views = optim_views if plot.get("timeline") == "generation" else sim_views
            views.append(_plot_view(plot))
        for root, timeline in sorted(self._series_roots.items()):
            views = optim_views if timeline == "generation" else sim_views
            views.append(rrb.TimeSeriesView(origin=root, name=f"{root} ({timeline})"))
        if self._has_log:
            sim_views.append(rrb.TextLogView(origin="log", name="log"))
        right = rrb.Vertical(*sim_views, *optim_views)
        space = rrb.Spatial3DView if self._scene_dims() == 3 else rrb.Spatial2DView
        scene = space(origin="/", contents="world/**", name="scene (sim_time)")
        layout = rrb.Horizontal(scene, right, column_shares=[3, 2]) if self._has_world else right
        timeline = "sim_time" if "sim_time" in self._timelines else "generation"
        return rrb.Blueprint(
            layout,
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(timeline=timeline, state="expanded"),  # play and scrub stay at hand
        )

    def close(self) -> None:
        """Send buffered scalars, the final front (static: visible on every timeline), blueprint."""
        if self._closed:
            return
        self._closed = True
        try:
            self._flush_pending()
            if self._last_front is not None:
                self.rec.log("optim/pareto_final", _Y_UP, static=True)
                self.rec.log(
                    "optim/pareto_final",
                    rr.Points2D(self._last_front, radii=_PARETO_RADIUS, colors=(230, 140, 20)),
                    static=True,
                )
            self.rec.send_blueprint(self.blueprint())
            self.rec.flush()
        finally:
            self.rec.disconnect()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
