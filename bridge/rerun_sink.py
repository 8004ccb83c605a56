"""Rerun .rrd view of a run: the scene (2D or 3D), the kind's plots of its state, state lanes,
the log, and the optimisation as Pareto and convergence charts; a blueprint with a tab for the
simulation (`sim_time`) and one for the optimisation (`generation`)."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bridge import rerun_map as rmap
from bridge import rerun_plots as rplots
from bridge.rerun_camera import SceneCamera
from bridge.rerun_optim import Y_UP as _Y_UP
from bridge.rerun_optim import OptimCharts, arrange
from bridge.sink import ClosesOnExit
from sim.core.frames import Frame, Timeline

_LOG_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}
_TEXT_RADIUS = rr.Radius.ui_points(2.0)
_CUBE_RADIUS = rr.Radius.ui_points(1.0)
_KINDS = ("lines", "arrows", "spheres", "cubes", "cylinders", "texts")
#: 2D draw order by primitive kind; later entities of a kind are drawn over earlier ones
_DRAW_ORDER = {"lines": 10.0, "cubes": 10.0, "spheres": 20.0, "cylinders": 20.0}
_DRAW_ORDER |= {"arrows": 30.0, "texts": 40.0}
_Sized = tuple[rrb.View, float]  # a view and its height share in a column
#: distinct colours for the series of one plot (when the kind gives none)
_PALETTE = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
    (174, 199, 232), (255, 187, 120),
)  # fmt: skip
#: a sim_time plot of more series is split; a page of the plot column shows at most this many
PAGE_SERIES, PAGE_VIEWS = 4, 3
_COLUMN_PX = 880.0  # about the height of the simulation tab's column in a 1000 px window
_FOCUS_PAD = 0.08  # share of the focused extent added on each side of the scene view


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


class RerunSink(ClosesOnExit):
    """Maps frames to Rerun archetypes, by schema, into one recording saved to `path`.

    Scalars (objective bests, generic state leaves), state changes and scene geometry are
    buffered and sent as columns (`send_columns`, ~100x faster than one `log` per row) when
    `max_pending` rows are waiting and at `flush()`/`close()`; a scene row equal to the
    previous one at its path is skipped, a state lane gets a row only when it changes. What
    the blueprint shows comes from the kind's `/views` frame (plots, lanes, objective axes,
    Pareto pairs, the entities the scene frames), resolved against the paths that have data;
    the sink never names a kind. The optimisation charts and the series styles are drawn at
    `flush()` and `close()`, the blueprint is sent at `close()`, once everything is known.
    With `early_blueprint` (live viewers, `tools/viewer.py`) one is also sent as soon as the
    kind's `/views` and the scene (the robot, when the kind names a camera target) are
    known, so a live viewer gets the camera and layout at the start; the viewer makes the
    last one sent active, and the one at `close()` completes it (a run's own .rrd, opened
    after the run, keeps the single blueprint).
    The .rrd is not crash-safe (a truncated one cannot be read back): it is a view, the MCAP
    is the record.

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
        early_blueprint: bool = False,
    ) -> None:
        self.path = Path(path)
        self._early_blueprint = early_blueprint  # also send one once the scene is known
        self._views_seen = False
        self.rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self.rec.set_log_time_enabled(False)
        if target is None:
            self.rec.save(self.path)
        else:
            target(self.rec)
        self._handlers: dict[str, Callable[[Frame], None]] = {
            "foxglove.SceneUpdate": self._scene,
            "foxglove.Log": self._log,
            "foxglove.PosesInFrame": self._poses,
            "foxglove.FrameTransforms": self._transforms,
            "cosim.Generation": self._generation,
            "cosim.Solutions": self._solutions,
            "cosim.Views": self._views,
            "cosim.Verification": self._verification,
            "cosim.Quality": self._quality,
        }
        self._pending: dict[str, tuple[Timeline, list[int], list[float]]] = {}
        self._n_pending = 0
        self._max_pending = max_pending
        self._rows: dict[str, _Rows] = {}  # geometry not yet sent, by entity path
        self._scene_paths: dict[str, set[str]] = {}  # topic -> entity paths it drew
        self._series_roots: dict[str, Timeline] = {}
        self._leaves: dict[str, set[str]] = {}  # state root -> leaf paths with scalars
        self._clocks: dict[str, tuple[bool, int]] = {}  # leaf -> (repeats sim_time?, samples)
        self._specs: list[rplots.PlotSpec] = []  # the kind's own plots (its /views frame)
        self._lane_of: dict[str, tuple[rplots.PlotSpec, str] | None] = {}  # leaf -> lane
        self._lanes: dict[str, tuple[Timeline, list[int], list[str]]] = {}  # not yet sent
        self._lane_last: dict[str, str] = {}  # lane path -> its last state
        self._lane_values: dict[str, set[str]] = {}  # lane path -> states seen
        self._styled: dict[str, Any] = {}  # path -> the style logged there
        self._focus: set[str] = set()  # scene entity ids the scene view frames
        self._extent: list[float] | None = None  # [x0, y0, x1, y1] of the focused geometry
        self._entity_order: dict[str, int] = {}  # scene entity path -> first appearance
        self._optim = OptimCharts(self.rec)
        self._camera = SceneCamera()  # the 3D eye on the robot, hidden entities, legend
        self._solution_leaf = ""  # the lane naming the simulated solution (Views.solution)
        self._outcomes: dict[int, bool | None] = {}  # result.json index -> passed
        self._dims: int | None = None  # 2 (planar, y up) or 3; fixed at the first scene flush
        self._frame_parent: dict[str, str] = {}  # frame id -> parent frame id (FrameTransforms)
        self._tf: dict[str, list] = {}  # entity path -> [(t, translation, quaternion)] to send
        self._meshes: list[tuple[str, Timeline, int, list]] = []  # triangle rows to send
        self._timelines: set[Timeline] = set()
        self._has_world = False
        self._has_log = False
        self._log_rows = 0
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
        if self._early_blueprint and self._scene_known():
            self._early_blueprint = False
            self.flush()
            self.rec.send_blueprint(self.blueprint())

    def _scene_known(self) -> bool:
        """The kind's /views and the scene are known (and the robot, if the camera follows
        one): enough for a blueprint worth sending early."""
        if not (self._views_seen and self._has_world):
            return False
        return self._camera.spec is None or self._camera.eye() is not None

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

    def _flush_pending(self) -> None:
        dims = self._scene_dims()
        for path, rows in self._rows.items():
            if rows.times:
                self._style_geometry(path, rows.kind, dims)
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
        for path, (timeline, times, states) in self._lanes.items():
            if times:
                self.rec.send_columns(
                    path,
                    indexes=[_time_column(timeline, times)],
                    columns=rr.StateChange.columns(state=states),
                )
        self._lanes.clear()
        self._n_pending = 0

    def _style_geometry(self, path: str, kind: str, dims: int) -> None:
        """Once per path: labels shown for texts; in 2D, a draw order (points over lines,
        arrows over points, later entities over earlier ones: fingers over candidates)."""
        if path in self._styled:
            return
        fields: dict[str, Any] = {"show_labels": True} if kind == "texts" else {}
        if dims == 2:
            base = path.rsplit("/", 1)[0]
            order = self._entity_order.get(base, 0)
            fields["draw_order"] = _DRAW_ORDER.get(kind, 20.0) + 0.01 * min(order, 99)
        self._styled[path] = fields
        archetype = _ARCHETYPES[(kind, dims)][0]
        if fields:
            self.rec.log(path, archetype.from_fields(**fields), static=True)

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
            self._entity_order.setdefault(base, len(self._entity_order))
            focused = str(entity.get("id", "")) in self._focus
            for kind in _KINDS:
                prims = entity.get(kind) or []
                self._geometry(f"{base}/{kind}", kind, frame.timeline, t, prims)
                if focused and prims and (box := rmap.extent(kind, prims)) is not None:
                    self._extend(box)
            self._camera.entity(str(entity.get("id", "")), base, entity)
            self._triangles(f"{base}/triangles", frame.timeline, t, entity.get("triangles") or [])

    def _extend(self, box: tuple[float, float, float, float]) -> None:
        if self._extent is None:
            self._extent = list(box)
            return
        e = self._extent
        e[0], e[1] = min(e[0], box[0]), min(e[1], box[1])
        e[2], e[3] = max(e[2], box[2]), max(e[3], box[3])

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
            self._camera.transform(self._frame_path(child), translation, rotation)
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
        self._log_rows += 1
        level = _LOG_LEVELS.get(frame.data.get("level", 2), "INFO")
        text = str(frame.data.get("message", ""))
        self.rec.log(frame.topic.strip("/"), rr.TextLog(text, level=level))

    def _generation(self, frame: Frame) -> None:
        data = frame.data
        self._optim.generation(frame.log_time_ns, data)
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
        """A stage's solutions: points in the Pareto charts (the full records live in the MCAP)."""
        self._optim.solutions(frame.data)

    def _quality(self, frame: Frame) -> None:
        """The GA's front against the exact one: a chart of the optimisation tab."""
        self._optim.add_quality(frame.log_time_ns, frame.data.get("hv_ratio"))

    def _verification(self, frame: Frame) -> None:
        """A simulated solution's outcome: its lane state and its Pareto point take its colour."""
        index, passed = frame.data.get("solution"), frame.data.get("passed")
        if isinstance(index, int):
            self._outcomes[index] = passed if isinstance(passed, bool) else None
            self._optim.outcome(index, self._outcomes[index])

    def _views(self, frame: Frame) -> None:
        """The kind's presentation: scene kind, plots, objective axes, Pareto pairs, focus."""
        self._views_seen = True
        self._specs = rplots.parse(frame.data.get("plots") or [])
        self._solution_leaf = str(frame.data.get("solution") or "").strip("/")
        self._lane_of.clear()
        self._optim.views(frame.data)
        self._focus = {str(f) for f in frame.data.get("focus") or []}
        self._camera.views(frame.data)
        self._camera.log_legend(self.rec)
        if self._dims is None and frame.data.get("scene") in ("2d", "3d"):
            self._scene_kind = frame.data["scene"]

    def _lane(self, path: str) -> tuple[rplots.PlotSpec, str] | None:
        """The state plot and series name a leaf belongs to, if one shows it as states."""
        if path not in self._lane_of:
            found = None
            for spec in self._specs:
                if not spec.lanes:
                    continue
                for series in spec.series:
                    m = series.pattern.match(path)
                    if m:
                        found = (spec, rplots.resolve_name(series, m, path))
                        break
                if found:
                    break
            self._lane_of[path] = found
        return self._lane_of[path]

    def _generic(self, frame: Frame) -> None:
        root = frame.topic.strip("/")
        self._series_roots.setdefault(root, frame.timeline)
        leaves = self._leaves.setdefault(root, set())
        t = frame.log_time_ns
        for leaf, value in rmap.leaves(frame.data):
            path = f"{root}/{leaf}"
            if self._specs and self._lane(path) is not None:
                self._state(path, frame.timeline, t, rplots.state_text(value))
            elif isinstance(value, int | float):
                leaves.add(path)
                self._scalar(path, frame.timeline, t, float(value))
                if frame.timeline == "sim_time":
                    same, n = self._clocks.get(path, (True, 0))
                    self._clocks[path] = (same and abs(float(value) - 1e-9 * t) <= 1e-6, n + 1)

    def _plottable(self, root: str) -> set[str]:
        """Leaves of `root` worth a generic plot: not those that repeat the timeline (a `t`
        in seconds is a straight line against sim_time)."""
        clocks = {p for p, (same, n) in self._clocks.items() if same and n > 1}
        return self._leaves.get(root, set()) - clocks

    def _state(self, path: str, timeline: Timeline, t: int, state: str) -> None:
        """A state leaf: a row only when it changes (a lane of the state timeline)."""
        if self._lane_last.get(path) == state:
            return
        self._lane_last[path] = state
        self._lane_values.setdefault(path, set()).add(state)
        entry = self._lanes.get(path)
        if entry is None:
            entry = self._lanes[path] = (timeline, [], [])
        entry[1].append(t)
        entry[2].append(state)
        self._n_pending += 1

    # -- closing ----------------------------------------------------------------------------

    def _all_leaves(self) -> set[str]:
        return set().union(*self._leaves.values()) if self._leaves else set()

    def _style_series(self) -> None:
        """Legend names and colours of the plotted series, labels and colours of each lane's
        states; static (they hold on every timeline), logged again only when they change."""
        leaves = self._all_leaves()
        plotted = [rplots.resolve(spec, leaves) for spec in self._specs if not spec.lanes]
        for root in self._series_roots:
            if not rplots.covers(self._specs, root):
                plotted += [lines for _, lines in rplots.fallback(root, self._plottable(root))]
        for lines in plotted:
            for i, line in enumerate(lines):
                colour = line.color or _PALETTE[i % len(_PALETTE)]
                style = ("series", line.name, tuple(colour))
                if self._styled.get(line.path) != style:
                    self._styled[line.path] = style
                    series = rr.SeriesLines(names=line.name, colors=colour)
                    self.rec.log(line.path, series, static=True)
        for path, values in self._lane_values.items():
            lane = self._lane(path)
            if lane is None:
                continue
            spec, name = lane
            states = sorted(values, key=rplots.natural_key)
            solution = path == self._solution_leaf
            known = tuple(sorted(self._outcomes.items())) if solution else ()
            style = ("states", tuple(states), known)
            if self._styled.get(path) == style:
                continue
            self._styled[path] = style
            labels, colours = [], []
            for k, state in enumerate(states):
                label, colour = rplots.state_style(spec.states or (), name, state)
                if solution:
                    label, colour = self._optim.outcome_style(label, state)
                labels.append(label)
                colours.append(colour or _PALETTE[k % len(_PALETTE)])
            config = rr.StateConfiguration(values=states, labels=labels, colors=colours)
            self.rec.log(path, config, static=True)

    def _scene_view(self) -> rrb.View:
        if self._scene_dims() == 3:
            return self._camera.scene_3d()
        bounds = None
        if self._extent is not None:
            x0, y0, x1, y1 = self._extent
            pad = _FOCUS_PAD * max(x1 - x0, y1 - y0, 1e-6)
            # the world is drawn y up (a y-flip at `world`): the view's y is minus the world's
            bounds = rrb.VisualBounds2D(
                x_range=[x0 - pad, x1 + pad], y_range=[-(y1 + pad), -(y0 - pad)]
            )
        return rrb.Spatial2DView(
            origin="/", contents="world/**", name="scene", visual_bounds=bounds
        )

    def _plot_views(self) -> tuple[list[list[_Sized]], list[_Sized], list[_Sized]]:
        """(sim_time plots grouped by the kind's plot, generation plots, state-lane views),
        each with its height share; a sim_time plot of more than `PAGE_SERIES` series is split
        (six wheels: two plots of three, each with its whole legend)."""
        leaves = self._all_leaves()
        sim: list[list[_Sized]] = []
        optim: list[_Sized] = []
        lanes: list[_Sized] = []
        for spec in self._specs:
            if spec.lanes:
                lines = rplots.resolve(spec, self._lane_values)
                if lines:
                    lanes.append((_lane_view(spec.name, lines), _lane_px(len(lines))))
                continue
            optimised = spec.timeline == "generation"
            parts = rplots.chunks(rplots.resolve(spec, leaves), size=PAGE_SERIES)
            group: list[_Sized] = []
            for i, part in enumerate(parts):
                suffix = f" ({i + 1}/{len(parts)})" if len(parts) > 1 else ""
                group.append((_series_view(spec.name + suffix, part), _share(len(part))))
            if optimised:
                optim += group
            elif group:
                sim.append(group)
        for root, timeline in sorted(self._series_roots.items()):
            if rplots.covers(self._specs, root):
                continue
            for name, lines in rplots.fallback(root, self._plottable(root)):
                sized = (_series_view(name, lines), _share(len(lines)))
                if timeline == "generation":
                    optim.append(sized)
                else:
                    sim.append([sized])
        return sim, optim, lanes

    def _plot_column(self, lanes: list[_Sized], groups: list[list[_Sized]]) -> rrb.Container | None:
        """The lanes on top, then the plots in pages of at most `PAGE_VIEWS` (tabs when there
        are several): a plot tall enough for its legend and ticks, not a dozen squashed ones."""
        pages: list[list[_Sized]] = []
        for group in groups:
            if pages and len(pages[-1]) + len(group) <= PAGE_VIEWS:
                pages[-1] += group
            else:
                pages.append(list(group))
        containers: list[rrb.Container] = []
        for page in pages:
            names = []
            for view, _ in page:
                base = str(view.name).split(" (", 1)[0] if view.name else ""
                base = re.sub(
                    r"\s*\[[^\]]*\]", "", base
                )  # a tab names quantities; units are on the plots
                if base not in names:
                    names.append(base)
            shares = [share for _, share in page]
            containers.append(
                rrb.Vertical(*[v for v, _ in page], row_shares=shares, name=" · ".join(names))
            )
        plots: rrb.Container | None = None
        if len(containers) > 1:
            plots = rrb.Tabs(*containers, active_tab=0)
        elif containers:
            plots = containers[0]
        if not lanes:
            return plots
        lane_px = sum(share for _, share in lanes)
        items = [v for v, _ in lanes] + ([plots] if plots is not None else [])
        shares = [share for _, share in lanes] + (
            [max(_COLUMN_PX - lane_px, 300.0)] if plots else []
        )
        return rrb.Vertical(*items, row_shares=shares)

    def blueprint(self) -> rrb.Blueprint:
        """A tab for the simulation (scene, log, state lanes and plots on `sim_time`) and one
        for the optimisation (Pareto and convergence charts, readable on either timeline);
        only views that have data."""
        sim_plots, optim_plots, lanes = self._plot_views()
        tabs: list[rrb.Container] = []
        column = self._plot_column(lanes, sim_plots)
        log = None
        if self._has_log:
            columns = rrb.archetypes.TextLogColumns(
                timeline_columns=[rrb.components.TimelineColumn("sim_time")],
                text_log_columns=[
                    rrb.components.TextLogColumn("EntityPath", visible=False),
                    rrb.components.TextLogColumn("LogLevel"),
                    rrb.components.TextLogColumn("Body"),
                ],
            )
            log = rrb.TextLogView(origin="log", name="log", columns=columns)
        name = "simulation (sim_time)"
        if self._has_world:
            log_share = 0.6 + 0.2 * min(self._log_rows, 6)  # the scene's is 5
            scene, log, log_share = self._camera.with_legend(self._scene_view(), log, log_share)
            left = rrb.Vertical(scene, log, row_shares=[5, log_share]) if log else None
            left = left or scene
            if column is not None:
                tabs.append(rrb.Horizontal(left, column, column_shares=[3, 2], name=name))
            else:
                tabs.append(rrb.Vertical(left, name=name))
        elif column is not None or log:
            tabs.append(
                rrb.Vertical(*([column] if column else []), *([log] if log else []), name=name)
            )
        pareto, convergence = self._optim.blueprint_views()
        convergence += [v for v, _ in optim_plots]
        name = "optimisation (generation)"
        if pareto and convergence:
            charts = (arrange(pareto), arrange(convergence))
            tabs.append(rrb.Horizontal(*charts, column_shares=[3, 2], name=name))
        elif pareto:
            tabs.append(rrb.Vertical(arrange(pareto), name=name))
        elif convergence:
            tabs.append(rrb.Vertical(arrange(convergence), name=name))
        layout = tabs[0] if len(tabs) == 1 else rrb.Tabs(*tabs, active_tab=0)
        timeline = "sim_time" if "sim_time" in self._timelines else "generation"
        return rrb.Blueprint(
            layout if tabs else rrb.Vertical(),
            rrb.BlueprintPanel(state="collapsed"),
            rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(timeline=timeline, state="collapsed"),  # play and scrub stay
        )

    def flush(self) -> None:
        """Send what is buffered now (a live viewer shows it); `close()` does this too."""
        self._flush_pending()
        self._optim.draw()
        self._style_series()

    def close(self) -> None:
        """Send buffered rows, the optimisation charts, the series styles and the blueprint."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush()
            self.rec.send_blueprint(self.blueprint())
            self.rec.flush()
        finally:
            self.rec.disconnect()


def _contents(lines: list[rplots.Line]) -> tuple[str, list[str]]:
    """(origin, contents) naming exactly the paths of `lines` (no wildcards)."""
    origin = rplots.common_origin([line.path for line in lines])
    rel = [line.path[len(origin) :].strip("/") if origin else line.path for line in lines]
    return (origin or "/"), [f"$origin/{r}" if origin else f"/{r}" for r in rel]


def _share(series: int) -> float:
    """Height share of a plot: more room for more series (and the legend that lists them)."""
    return 0.7 + 0.15 * min(series, 12)


def _lane_px(lanes: int) -> float:
    """About the pixels a state timeline of `lanes` lanes needs (its axis and one row each)."""
    return 60.0 + 34.0 * min(lanes, 9)


def _series_view(name: str, lines: list[rplots.Line]) -> rrb.TimeSeriesView:
    origin, contents = _contents(lines)
    legend = rrb.PlotLegend(corner="RightTop", visible=len(lines) > 1)
    return rrb.TimeSeriesView(origin=origin, contents=contents, name=name, plot_legend=legend)


def _lane_view(name: str, lines: list[rplots.Line]) -> rrb.StateTimelineView:
    origin, contents = _contents(lines)
    return rrb.StateTimelineView(origin=origin, contents=contents, name=name)
