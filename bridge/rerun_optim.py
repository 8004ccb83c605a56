"""The optimisation in Rerun: Pareto charts and convergence charts, drawn as 2D geometry.

Rerun's time-series view plots against the active timeline only, so curves logged per
generation are empty while a reviewer looks at `sim_time`, and its 2D view has one scale for
both axes and no axes at all. These charts (see `bridge.rerun_chart`) have named axes with
units and ticks, and read on either timeline:

- a Pareto chart per objective pair (`optim/pareto/<x>-<y>`): the front of the generation
  under the time cursor (on the `generation` timeline: scrub to watch it grow), the final
  front as a line, the GA's final population, and the refined and exact solutions labelled
  with their index in result.json (static: shown on every timeline);
- a convergence chart per objective (`optim/convergence/<name>`: the best value per
  generation), the hypervolume, the feasible count and, while nothing is feasible, the least
  constraint violation; static curves with a cursor at the current generation.

Charts are fitted to everything known when drawn (at `draw`, the sink's flush and close); if
a later draw needs other limits, everything is drawn again, so a live view stays consistent.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bridge import rerun_chart as chart

Y_UP = rr.Transform3D(scale=[1.0, -1.0, 1.0])  # Rerun's 2D views draw y down

FRONT = (90, 150, 255)
FINAL = (255, 165, 40)
POPULATION = (130, 130, 130)
STAGE_COLOURS = {"refined": (240, 70, 70), "exact": (70, 220, 120)}
OTHER_STAGE = (200, 200, 200)
AXES = (170, 170, 170)
GRID = (50, 50, 55)
TEXT = (215, 215, 215)
CURSOR = (235, 235, 235)
_LEGEND = {
    "front": "generation's front",
    "final": "final front",
    "population": "final population",
    "refined": "refined (IPOPT)",
    "exact": "exact Pareto set",
}
PARETO_WIDTH = 1.6
CONVERGENCE_WIDTH = 3.0
# pixels a chart unit takes in its view in a 1600 x 1000 window (label offsets follow from it):
# one Pareto chart fills the left 3/5 of the tab, several share it in a grid of two columns;
# the convergence charts are stacked in the right 2/5 (the whole width without Pareto charts)
_TAB_W, _TAB_H, _TITLE_H = 1600.0, 900.0, 30.0


def pareto_px(charts: int) -> float:
    return 480.0 if charts <= 1 else 250.0


def convergence_px(charts: int, beside_pareto: bool) -> float:
    width = _TAB_W * (0.4 if beside_pareto else 1.0)
    height = _TAB_H / max(charts, 1) - _TITLE_H
    return max(60.0, min(width / (CONVERGENCE_WIDTH + 0.4), height / 1.25))


_PT = rr.Radius.ui_points


@dataclass
class _Axis:
    name: str
    label: str
    unit: str = ""
    scale: float = 1.0
    sense: str = "min"

    @property
    def title(self) -> str:
        text = f"{self.label} [{self.unit}]" if self.unit else self.label
        return f"{text} ({self.sense})"


@dataclass
class _Drawn:
    frame: chart.ChartFrame
    sent: int = 0  # generations whose time-stamped rows are sent
    legend: tuple[str, ...] = ()


@dataclass
class OptimCharts:
    rec: rr.RecordingStream
    axes: dict[str, _Axis] = field(default_factory=dict)
    pairs: list[tuple[str, str]] = field(default_factory=list)
    names: list[str] = field(default_factory=list)
    generations: list[int] = field(default_factory=list)
    fronts: list[np.ndarray] = field(default_factory=list)
    best: list[dict[str, float]] = field(default_factory=list)
    extras: dict[str, list[float]] = field(default_factory=dict)  # hypervolume, feasible, cv_min
    stages: list[tuple[str, int, list[dict[str, Any]]]] = field(default_factory=list)
    _n_solutions: int = 0
    _drawn: dict[str, _Drawn] = field(default_factory=dict)
    _dirty: bool = False

    # -- input --------------------------------------------------------------------------------

    def views(self, data: dict[str, Any]) -> None:
        for a in data.get("objectives") or []:
            self.axes[a["name"]] = _Axis(
                a["name"],
                a.get("label") or a["name"].replace("_", " "),
                a.get("unit", ""),
                float(a.get("scale", 1.0)),
                a.get("sense", "min"),
            )
        self.pairs = [(str(x), str(y)) for x, y in data.get("pareto") or []]

    def generation(self, g: int, data: dict[str, Any]) -> None:
        names = [str(n) for n in data.get("objectives") or []]
        self.names = names or self.names
        for name, sense in zip(self.names, data.get("senses") or [], strict=False):
            if name not in self.axes:
                self.axes[name] = _Axis(name, name.replace("_", " "), sense=sense)
        front = np.asarray(data.get("front") or [], dtype=np.float64)
        if front.ndim != 2 or front.shape[1] != len(self.names):
            front = np.zeros((0, len(self.names)))
        self.generations.append(int(g))
        self.fronts.append(front)
        self.best.append({k: float(v) for k, v in (data.get("best") or {}).items() if _finite(v)})
        for key in ("hypervolume", "feasible", "cv_min"):
            value = data.get(key)
            self.extras.setdefault(key, []).append(float(value) if _finite(value) else math.nan)
        self._dirty = True

    def solutions(self, data: dict[str, Any]) -> None:
        """A stage's solutions, numbered as result.json lists them (stages in frame order)."""
        sols = list(data.get("solutions") or [])
        self.stages.append((str(data.get("stage", "solutions")), self._n_solutions, sols))
        self._n_solutions += len(sols)
        self._dirty = True

    # -- what is shown ------------------------------------------------------------------------

    def axis(self, name: str) -> _Axis:
        return self.axes.get(name) or _Axis(name, name.replace("_", " "))

    def shown_pairs(self) -> list[tuple[str, str]]:
        if len(self.names) < 2 or not any(len(f) for f in self.fronts):
            return []
        pairs = [p for p in self.pairs if p[0] in self.names and p[1] in self.names]
        return pairs or list(itertools.combinations(self.names, 2))[:3]

    def _convergence(self) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
        """(key, view name, generations, values) of each convergence chart with data."""
        gens = np.asarray(self.generations, float)
        out = []
        for name in self.names:
            a = self.axis(name)
            values = np.array([b.get(name, math.nan) for b in self.best]) * a.scale
            unit = f" [{a.unit}]" if a.unit else ""
            out.append((name, f"best {a.label}{unit} ({a.sense}) by generation", gens, values))
        for key, title in (
            ("hypervolume", "hypervolume of the front"),
            ("feasible", "feasible solutions on the front"),
            ("cv_min", "least constraint violation"),
        ):
            values = np.asarray(self.extras.get(key) or [], float)
            if key == "cv_min" and not np.any(values > 0):
                continue  # feasible from the start: nothing to show
            if key == "feasible" and not np.any(values > 1):
                continue  # one best solution (a single objective): nothing to show
            out.append((key, f"{title} by generation", gens, values))
        return [c for c in out if np.isfinite(c[3]).any()]

    # -- drawing ------------------------------------------------------------------------------

    def draw(self) -> None:
        """Log every chart with what is known now (again, whole, where its limits changed)."""
        if not self._dirty:
            return
        self._dirty = False
        for x, y in self.shown_pairs():
            self._draw_pareto(x, y)
        charts = self._convergence()
        px = convergence_px(len(charts), bool(self.shown_pairs()))
        for key, _name, gens, values in charts:
            self._draw_convergence(key, gens, values, px)

    def _root(self, key: str) -> str:
        return f"optim/{key}"

    def _start(self, key: str, frame: chart.ChartFrame) -> tuple[str, int]:
        """The chart's entity path and the first generation whose rows must be sent."""
        root = f"{self._root(key)}/chart"
        drawn = self._drawn.get(key)
        if drawn is None:
            self.rec.log(root, Y_UP, static=True)
        if drawn is None or drawn.frame != frame:
            self._drawn[key] = drawn = _Drawn(frame)
            self._frame(root, frame)
        start = drawn.sent
        drawn.sent = len(self.generations)
        return root, start

    def _frame(self, root: str, frame: chart.ChartFrame) -> None:
        grid = rr.LineStrips2D(frame.grid(), colors=GRID, radii=_PT(0.5))
        axes = rr.LineStrips2D(frame.axes(), colors=AXES, radii=_PT(0.75))
        self.rec.log(f"{root}/grid", grid, static=True)
        self.rec.log(f"{root}/axes", axes, static=True)
        self.rec.log(f"{root}/ticks", _labels(frame.tick_labels(), TEXT), static=True)

    def _titles(self, root: str, frame: chart.ChartFrame, x_title: str, y_title: str) -> None:
        self.rec.log(f"{root}/titles", _labels(frame.titles(x_title, y_title), TEXT), static=True)

    def _pareto_points(self, stage_sols: list[dict[str, Any]], x: str, y: str) -> np.ndarray:
        ax, ay = self.axis(x), self.axis(y)
        rows = []
        for s in stage_sols:
            obj = s.get("objectives") or {}
            if s.get("feasible", True) and _finite(obj.get(x)) and _finite(obj.get(y)):
                rows.append((obj[x] * ax.scale, obj[y] * ay.scale))
        return np.array(rows, float).reshape(-1, 2)

    def _draw_pareto(self, x: str, y: str) -> None:
        ax, ay = self.axis(x), self.axis(y)
        i, j = self.names.index(x), self.names.index(y)
        scale = np.array([ax.scale, ay.scale])
        fronts = [f[:, [i, j]] * scale for f in self.fronts]
        stages = [(*stage, self._pareto_points(stage[2], x, y)) for stage in self.stages]
        every = np.vstack([*fronts, *(p for *_, p in stages), np.zeros((0, 2))])
        px = pareto_px(len(self.shown_pairs()))
        frame = chart.chart_frame(every[:, 0], every[:, 1], PARETO_WIDTH, px=px)
        root, start = self._start(f"pareto/{x}-{y}", frame)
        self._titles(root, frame, ax.title, ay.title)
        legend: list[tuple[str, tuple[int, int, int]]] = [(_LEGEND["front"], FRONT)]
        final = next((f for f in reversed(fronts) if len(f)), None)
        if final is not None:
            line = frame.place(final[np.argsort(final[:, 0])])
            points = rr.Points2D(line, colors=FINAL, radii=_PT(3.0))
            if len(self.names) == 2:  # a front of two objectives is a curve; a projection is not
                strip = rr.LineStrips2D([line], colors=FINAL, radii=_PT(1.0))
                self.rec.log(f"{root}/final", strip, points, static=True)
            else:
                self.rec.log(f"{root}/final", points, static=True)
            legend.append((_LEGEND["final"], FINAL))
        for stage, base, sols, points in stages:
            if not len(points):
                continue
            if stage == "ga":
                self.rec.log(
                    f"{root}/population",
                    rr.Points2D(frame.place(points), colors=POPULATION, radii=_PT(2.0)),
                    static=True,
                )
                legend.insert(0, (_LEGEND["population"], POPULATION))
                continue
            colour = STAGE_COLOURS.get(stage, OTHER_STAGE)
            labels = None
            if stage != "exact":  # an exact set is a front, not a few picks
                index = [
                    base + k
                    for k, s in enumerate(sols)
                    if s.get("feasible", True)
                    and _finite((s.get("objectives") or {}).get(x))
                    and _finite((s.get("objectives") or {}).get(y))
                ]
                labels = [f"#{n}" for n in index]
            radius = 4.5 if stage == "exact" else 5.5
            self.rec.log(
                f"{root}/{stage}",
                rr.Points2D(
                    frame.place(points),
                    colors=colour,
                    radii=_PT(radius),
                    labels=labels,
                    show_labels=labels is not None,
                    draw_order=40.0 if stage == "exact" else 50.0,
                ),
                static=True,
            )
            legend.append((_LEGEND.get(stage, stage), colour))
        self._legend(root, frame, legend)
        self._drawn[f"pareto/{x}-{y}"].legend = tuple(t for t, _ in legend)
        rows = [frame.place(f) for f in fronts[start:]]
        if start == 0:  # the rows carry positions only: their style, once, holds on every row
            style = rr.Points2D.from_fields(colors=FRONT, radii=_PT(3.0))
            self.rec.log(f"{root}/front", style, static=True)
        if rows:
            self.rec.send_columns(
                f"{root}/front",
                indexes=[_generations(self.generations[start:])],
                columns=rr.Points2D.columns(
                    positions=np.vstack([*rows, np.zeros((0, 2))])
                ).partition([len(r) for r in rows]),
            )

    def _legend(self, root: str, frame: chart.ChartFrame, entries: list) -> None:
        labels = frame.legend([t for t, _ in entries])
        self.rec.log(
            f"{root}/legend",
            rr.Points2D(
                labels.positions,
                labels=labels.texts,
                colors=[c for _, c in entries],
                radii=_PT(3.5),
                show_labels=True,
            ),
            static=True,
        )

    def _draw_convergence(self, key: str, gens: np.ndarray, values: np.ndarray, px: float) -> None:
        counts = key == "feasible"
        frame = chart.chart_frame(
            gens, values, CONVERGENCE_WIDTH, px=px, x_integer=True, y_integer=counts
        )
        root, start = self._start(f"convergence/{key}", frame)  # titled by its view
        ok = np.isfinite(values)
        line = frame.place(np.column_stack([gens[ok], values[ok]]))
        self.rec.log(
            f"{root}/line",
            rr.LineStrips2D([line], colors=FRONT, radii=_PT(1.25)),
            static=True,
        )
        if start >= len(gens):
            return
        if start == 0:
            style = rr.LineStrips2D.from_fields(colors=CURSOR, radii=_PT(0.75))
            self.rec.log(f"{root}/cursor", style, static=True)
        xs = np.array([frame.place_x(g) for g in gens[start:]])
        strips = [np.array([[x, 0.0], [x, chart.HEIGHT]]) for x in xs]
        self.rec.send_columns(
            f"{root}/cursor",
            indexes=[_generations(self.generations[start:])],
            columns=rr.LineStrips2D.columns(strips=strips).partition([1] * len(strips)),
        )
        step = 1.0 if counts else chart.step_of(frame.y_ticks) / 10
        shown = [(g, v) for g, v in zip(gens[start:], values[start:], strict=True)]
        positions, labels, lengths = [], [], []
        for g, v in shown:
            if math.isfinite(v):
                at = frame.place(np.array([[g, v]]))[0]
                text = f"{chart.tick_text(v, step)} (generation {int(g)})"
                positions += [at, frame.beside(at, text)]
                labels += ["", text]
                lengths.append(2)
            else:
                lengths.append(0)
        self.rec.send_columns(
            f"{root}/value",
            indexes=[_generations(self.generations[start:])],
            columns=rr.Points2D.columns(
                positions=np.array(positions, float).reshape(-1, 2),
                labels=labels,
                colors=np.full(len(labels), _rgba(CURSOR), np.uint32),
                radii=np.tile(np.array([float(_PT(3.0)), 0.0], np.float32), len(labels) // 2),
                show_labels=[True] * len(labels),
            ).partition(lengths),
        )

    # -- blueprint ----------------------------------------------------------------------------

    def blueprint_views(self) -> tuple[list[rrb.View], list[rrb.View]]:
        """(Pareto views, convergence views) of the charts drawn."""
        pareto = []
        for x, y in self.shown_pairs():
            key = f"pareto/{x}-{y}"
            if key in self._drawn:
                name = f"Pareto front: {self.axis(y).label} vs {self.axis(x).label}"
                pareto.append(self._view(key, name, labelled=True))
        convergence = []
        for key, name, *_ in self._convergence():
            if f"convergence/{key}" in self._drawn:
                convergence.append(self._view(f"convergence/{key}", name, labelled=False))
        return pareto, convergence

    def _view(self, key: str, name: str, labelled: bool) -> rrb.Spatial2DView:
        drawn = self._drawn[key]
        x_range, y_range = drawn.frame.view_bounds(titles=labelled, legend=drawn.legend)
        return rrb.Spatial2DView(
            origin=self._root(key),
            name=name,
            visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range),
        )


def _labels(labels: chart.Labels, colour: tuple[int, int, int]) -> rr.Points2D:
    return rr.Points2D(
        labels.positions,
        labels=labels.texts,
        colors=colour,
        radii=0.0,
        show_labels=True,
    )


def _generations(gens: list[int]) -> rr.TimeColumn:
    return rr.TimeColumn("generation", sequence=np.asarray(gens, dtype=np.int64))


def _rgba(rgb: tuple[int, int, int]) -> int:
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
