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
STAGE_COLOURS = {"refined": (175, 120, 255), "exact": (70, 200, 210)}
OTHER_STAGE = (200, 200, 200)
#: a simulated solution's outcome: passed, failed, not checked
PASSED = (60, 205, 90)
FAILED = (240, 60, 60)
UNCHECKED = (235, 235, 235)
AXES = (170, 170, 170)
GRID = (50, 50, 55)
TEXT = (215, 215, 215)
CURSOR = (235, 235, 235)
_LEGEND = {
    "front": "front at the cursor",
    "final": "final front",
    "population": "final population",
    "refined": "refined, not simulated",
    "exact": "exact Pareto set",
    "single": "one objective alone",
}
PARETO_WIDTH = 1.6
# the optimisation tab in a 1600 x 1000 window: the Pareto charts in its left 3/5, the other
# charts in the rest (the whole width without Pareto charts); a region of several charts has
# rows of two (the last alone when their number is odd: no empty cell)
_TAB_W, _TAB_H, _TITLE_H = 1600.0, 900.0, 30.0
_MARGIN_W, _MARGIN_H = 120.0, 100.0  # px of tick labels and titles beside and above/below


def cells(n: int, width: float) -> tuple[int, float, float]:
    """(columns, width, height) in px of each of `n` charts sharing a region `width` wide."""
    columns = 2 if n >= 3 and width >= 600 else 1
    rows = -(-max(n, 1) // columns)
    return columns, width / columns, _TAB_H / rows - _TITLE_H


def fit(cell_w: float, cell_h: float, margin_h: float = _MARGIN_H) -> tuple[float, float]:
    """(chart width in chart units, px per chart unit) filling a cell of that size."""
    box_w, box_h = max(cell_w - _MARGIN_W, 80.0), max(cell_h - margin_h, 50.0)
    width = min(max(box_w / box_h, 1.2), 4.0)
    return width, min(box_h, box_w / width)


def arrange(views: list[rrb.View]) -> rrb.Container:
    """Views in rows of two (as `cells` counts them), the last alone when odd."""
    if len(views) < 3:
        return rrb.Vertical(*views)
    rows = [rrb.Horizontal(*views[i : i + 2]) for i in range(0, len(views), 2)]
    return rrb.Vertical(
        *[r if len(views[i * 2 : i * 2 + 2]) > 1 else views[i * 2] for i, r in enumerate(rows)]
    )


_PT = rr.Radius.ui_points
_STAGE_WORDS = {"warm": "warm start", "ga": "GA", "refined": "refined (IPOPT)"}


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
    outcomes: dict[int, bool | None] = field(default_factory=dict)  # result.json index
    words: tuple[str, str] = ("passed", "failed")
    quality: dict[int, float] = field(default_factory=dict)  # generation -> hv share
    step_charts: list[dict[str, Any]] = field(default_factory=list)
    _n_solutions: int = 0
    _drawn: dict[str, _Drawn] = field(default_factory=dict)
    _layers_drawn: set[str] = field(default_factory=set)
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
        words = [str(w) for w in data.get("outcomes") or []]
        self.words = (words[0], words[1]) if len(words) == 2 else self.words
        self.step_charts = [c for c in data.get("steps") or [] if c.get("field")]
        self._dirty = True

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
        """A stage's solutions, numbered as result.json lists them: from the frame's `first`
        (else after the solutions before, as frames came)."""
        sols = list(data.get("solutions") or [])
        first = data.get("first")
        first = first if isinstance(first, int) and first >= 0 else self._n_solutions
        self.stages.append((str(data.get("stage", "solutions")), first, sols))
        self._n_solutions = max(self._n_solutions, first + len(sols))
        self._dirty = True

    def outcome(self, index: int, passed: bool | None) -> None:
        """Solution `index` was simulated: its point takes the outcome's colour."""
        self.outcomes[index] = passed
        self._dirty = True

    def add_quality(self, generation: int, ratio: Any) -> None:
        """The share of the exact front's hypervolume the GA's front reached (`/optim/quality`)."""
        if _finite(ratio):
            self.quality[int(generation)] = float(ratio)
            self._dirty = True

    def word(self, index: int) -> tuple[str, tuple[int, int, int]]:
        """(word, colour) of a simulated solution's outcome."""
        passed = self.outcomes.get(index)
        if passed is None:
            return "simulated", UNCHECKED
        return (self.words[0], PASSED) if passed else (self.words[1], FAILED)

    def outcome_style(self, label: str, state: str) -> tuple[str, tuple[int, int, int] | None]:
        """(label, colour) of a solution lane's state (the solution's index as text)."""
        if not state.isdigit() or int(state) not in self.outcomes:
            return label, None
        word, colour = self.word(int(state))
        if int(state) % 2:  # neighbours in the lane told apart: odd ones a shade darker
            colour = (round(colour[0] * 0.7), round(colour[1] * 0.7), round(colour[2] * 0.7))
        return f"{label} ({word})", colour

    # -- what is shown ------------------------------------------------------------------------

    def axis(self, name: str) -> _Axis:
        return self.axes.get(name) or _Axis(name, name.replace("_", " "))

    def shown_pairs(self) -> list[tuple[str, str]]:
        if len(self.names) < 2 or not any(len(f) for f in self.fronts):
            return []
        pairs = [p for p in self.pairs if p[0] in self.names and p[1] in self.names]
        return pairs or list(itertools.combinations(self.names, 2))[:3]

    def _index_of(self) -> list[tuple[str, int, dict[str, Any]]]:
        """(stage, result.json index, solution) of every solution known."""
        return [
            (st, first + k, sol) for st, first, sols in self.stages for k, sol in enumerate(sols)
        ]

    def _marks(self, name: str) -> list[tuple[float, str, tuple[int, int, int]]]:
        """(value, label, colour) of the solutions a convergence chart marks at its end: the
        simulated ones (in their outcome's colour) and the refined ones; only where no Pareto
        chart shows them (one objective, or a GA that found nothing feasible)."""
        a = self.axis(name)
        out: list[tuple[float, str, tuple[int, int, int]]] = []
        if self.shown_pairs():
            return out
        for stage, index, sol in self._index_of():
            value = (sol.get("objectives") or {}).get(name)
            if not _finite(value):
                continue
            if index in self.outcomes:
                word, colour = self.word(index)
                out.append((float(value) * a.scale, f"#{index} {word}", colour))
            elif stage == "refined":
                out.append((float(value) * a.scale, f"#{index}", STAGE_COLOURS["refined"]))
        best = [b.get(name) for b in self.best]
        if not any(_finite(v) for v in best):  # no feasible curve: the GA's best is still shown
            for stage, first, sols in self.stages:
                value = (sols[0].get("objectives") or {}).get(name) if sols else None
                if stage in ("ga", "warm") and first not in self.outcomes and _finite(value):
                    how = "" if sols[0].get("feasible", True) else ", infeasible"
                    out.append((float(value) * a.scale, f"#{first} GA best{how}", POPULATION))
        return out

    def _convergence(self) -> list[tuple[str, str, str, np.ndarray, np.ndarray]]:
        """(key, view name, y title, generations, values) of each chart over generations worth
        showing: at least two generations (a warm start's one generation is no curve)."""
        gens = np.asarray(self.generations, float)
        if len(gens) < 2:
            return []
        out = []
        for name in self.names:
            a = self.axis(name)
            values = np.array([b.get(name, math.nan) for b in self.best]) * a.scale
            unit = f" [{a.unit}]" if a.unit else ""
            view = f"best {a.label}{unit} ({a.sense}) by generation"
            if not np.isfinite(values).any():
                view = f"{a.label}{unit} ({a.sense}): nothing feasible in the GA; the solutions"
            out.append((name, view, a.title, gens, values))
        share = np.array([self.quality.get(int(g), math.nan) for g in gens]) * 100.0
        for key, title, y_title, values in (
            (
                "hypervolume",
                "hypervolume of the front",
                "hypervolume",
                self.extras.get("hypervolume"),
            ),
            (
                "feasible",
                "feasible solutions on the front",
                "solutions",
                self.extras.get("feasible"),
            ),
            ("cv_min", "least constraint violation", "violation", self.extras.get("cv_min")),
            ("hv_ratio", "share of the exact front's hypervolume reached", "share [%]", share),
        ):
            values = np.asarray(values if values is not None else [], float)
            if len(values) != len(gens):
                continue
            if key == "cv_min" and not np.any(values > 0):
                continue  # feasible from the start: nothing to show
            if key == "feasible" and not np.any(values > 1):
                continue  # one best solution (a single objective): nothing to show
            out.append((key, f"{title} by generation", y_title, gens, values))
        return [
            c
            for c in out
            if np.isfinite(c[4]).sum() >= 2 or (c[0] in self.names and self._marks(c[0]))
        ]

    def _steps(self) -> list[tuple[str, dict[str, Any], list[tuple[int, dict[str, Any]]]]]:
        """(key, step chart, [(index, solution)]) of each step chart some solution has data for."""
        out = []
        for n, spec in enumerate(self.step_charts):
            sols = [
                (index, sol)
                for stage, index, sol in self._index_of()
                if stage != "ga"
                and isinstance(sol.get(spec["field"]), list)
                and len(sol[spec["field"]]) >= 2
            ]
            if sols:
                out.append((f"steps{n}", spec, sols))
        return out

    def _others(self) -> int:
        return len(self._convergence()) + len(self._steps())

    def _cell(self) -> tuple[float, float]:
        """(width, px) of each non-Pareto chart."""
        width = _TAB_W * (0.4 if self.shown_pairs() else 1.0)
        _, w, h = cells(self._others(), width)
        return fit(w, h)

    # -- drawing ------------------------------------------------------------------------------

    def draw(self) -> None:
        """Log every chart with what is known now (again, whole, where its limits changed)."""
        if not self._dirty:
            return
        self._dirty = False
        for x, y in self.shown_pairs():
            self._draw_pareto(x, y)
        width, px = self._cell()
        for key, _name, y_title, gens, values in self._convergence():
            self._draw_convergence(key, y_title, gens, values, width, px)
        for key, spec, sols in self._steps():
            self._draw_steps(key, spec, sols, width, px)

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

    def _layers(self, x: str, y: str) -> dict[str, tuple[np.ndarray, list[str]]]:
        """The solutions of a Pareto chart by layer (population, refined, single, exact,
        passed, failed, simulated): their points (chart data units) and labels."""
        ax, ay = self.axis(x), self.axis(y)
        layers: dict[str, tuple[list, list[str]]] = {}
        for stage, index, s in self._index_of():
            obj = s.get("objectives") or {}
            if not (_finite(obj.get(x)) and _finite(obj.get(y))):
                continue
            simulated = index in self.outcomes
            if not simulated and not s.get("feasible", True):
                continue
            point = (obj[x] * ax.scale, obj[y] * ay.scale)
            if simulated:
                word, colour = self.word(index)
                layer = {PASSED: "passed", FAILED: "failed"}.get(colour, "simulated")
                label = f"#{index} {word}"
            elif stage in ("ga", "warm"):
                layer, label = "population", ""
            elif stage == "exact":
                layer, label = "exact", ""
            else:
                layer, label = (stage if stage in _LEGEND else "single"), f"#{index}"
            points, labels = layers.setdefault(layer, ([], []))
            points.append(point)
            labels.append(label)
        return {k: (np.array(p, float).reshape(-1, 2), lab) for k, (p, lab) in layers.items()}

    def _draw_pareto(self, x: str, y: str) -> None:
        ax, ay = self.axis(x), self.axis(y)
        i, j = self.names.index(x), self.names.index(y)
        scale = np.array([ax.scale, ay.scale])
        fronts = [f[:, [i, j]] * scale for f in self.fronts]
        layers = self._layers(x, y)
        every = np.vstack([*fronts, *(p for p, _ in layers.values()), np.zeros((0, 2))])
        _, w, h = cells(len(self.shown_pairs()), _TAB_W * 0.6)
        entries = 1 + int(any(len(f) for f in fronts)) + len(layers)
        per_row = max(1, int((w - _MARGIN_W) // 150))
        legend_px = 34.0 * -(-entries // per_row)
        width, px = fit(w, h, _MARGIN_H + legend_px)
        # one chart: the classic 1.6 box; several: each filling its cell, not much wider than tall
        width = PARETO_WIDTH if len(self.shown_pairs()) == 1 else min(width, 2.2)
        px = min(px, (w - _MARGIN_W) / width, 520.0)
        frame = chart.chart_frame(every[:, 0], every[:, 1], width, px=px)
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
        styles = {
            "population": (POPULATION, 2.0, 10.0, _LEGEND["population"]),
            "exact": (STAGE_COLOURS["exact"], 4.5, 40.0, _LEGEND["exact"]),
            "single": (OTHER_STAGE, 5.0, 45.0, _LEGEND["single"]),
            "refined": (STAGE_COLOURS["refined"], 5.0, 50.0, _LEGEND["refined"]),
            "simulated": (UNCHECKED, 6.5, 60.0, "simulated"),
            "passed": (PASSED, 6.5, 60.0, f"simulated: {self.words[0]}"),
            "failed": (FAILED, 6.5, 60.0, f"simulated: {self.words[1]}"),
        }
        for layer, (colour, radius, order, text) in styles.items():
            points, labels = layers.get(layer, (np.zeros((0, 2)), []))
            if not len(points):
                if f"{root}/{layer}" in self._layers_drawn:
                    self.rec.log(f"{root}/{layer}", rr.Clear(recursive=False), static=True)
                continue
            self._layers_drawn.add(f"{root}/{layer}")
            shown = any(labels)
            self.rec.log(
                f"{root}/{layer}",
                rr.Points2D(
                    frame.place(points),
                    colors=colour,
                    radii=_PT(radius),
                    labels=labels if shown else None,
                    show_labels=shown,
                    draw_order=order,
                ),
                static=True,
            )
            if layer == "population":
                legend.insert(0, (text, colour))
            else:
                legend.append((text, colour))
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

    def _draw_marks(self, root: str, frame: chart.ChartFrame, marks: list) -> None:
        """Labelled points (x, y, label, colour) on a chart, each label right of its point."""
        if not marks:
            return
        at = frame.place(np.array([(x, y) for x, y, *_ in marks], float))
        self.rec.log(
            f"{root}/solutions",
            rr.Points2D(at, colors=[c for *_, c in marks], radii=_PT(5.0), draw_order=60.0),
            static=True,
        )
        self.rec.log(
            f"{root}/solution_labels",
            rr.Points2D(
                [frame.left_of(p, t) for p, (*_, t, _c) in zip(at, marks, strict=True)],
                labels=[t for *_, t, _c in marks],
                colors=[c for *_, c in marks],
                radii=0.0,
                show_labels=True,
                draw_order=61.0,
            ),
            static=True,
        )

    def _draw_convergence(
        self, key: str, y_title: str, gens: np.ndarray, values: np.ndarray, width: float, px: float
    ) -> None:
        counts = key == "feasible"
        marks = (
            [(float(gens[-1]), v, t, c) for v, t, c in self._marks(key)]
            if key in self.names
            else []
        )
        ys = np.concatenate([values, [m[1] for m in marks]])
        frame = chart.chart_frame(gens, ys, width, px=px, x_integer=True, y_integer=counts)
        root, start = self._start(f"convergence/{key}", frame)
        if len(y_title) * frame.char > frame.width * 0.9:  # the view's name says it in full
            a = self.axis(key)
            y_title = f"[{a.unit}] ({a.sense})" if key in self.names and a.unit else y_title[:30]
        self._titles(root, frame, "generation", y_title)
        self._draw_marks(root, frame, marks)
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
                text = f"{chart.tick_text(v, step)} (gen. {int(g)})"
                # the value on the side away from the solutions marked at the end
                up = not any(m[1] > v for m in marks) if marks else True
                positions += [at, frame.above_left(at, text, up)]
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

    def _draw_steps(
        self, key: str, spec: dict[str, Any], sols: list, width: float, px: float
    ) -> None:
        """Each solution's per-step values as a line over the step number, infeasible steps
        marked red, the solution labelled at its last step."""
        value, ok_key = str(spec.get("value", "")), str(spec.get("feasible") or "")
        lines, marks, every = [], [], []
        for index, sol in sols:
            items = sol[spec["field"]]
            ys = np.array(
                [float(it.get(value)) if _finite(it.get(value)) else math.nan for it in items]
            )
            xs = np.arange(1, len(ys) + 1, dtype=float)
            bad = [bool(ok_key) and it.get(ok_key) is False for it in items]
            lines.append((index, xs, ys, bad))
            every.append(np.column_stack([xs, ys]))
        pts = np.vstack(every)
        frame = chart.chart_frame(pts[:, 0], pts[:, 1], width, px=px, x_integer=True)
        root, _ = self._start(f"steps/{key}", frame)
        unit = f" [{spec['unit']}]" if spec.get("unit") else ""
        self._titles(root, frame, str(spec.get("step") or "step"), f"{spec['label']}{unit}")
        colours, entries = [], []
        for index, xs, ys, bad in lines:
            ok = np.isfinite(ys)
            stage = next((st for st, i, _ in self._index_of() if i == index), "")
            colour = FINAL if stage == "refined" else POPULATION
            line = frame.place(np.column_stack([xs[ok], ys[ok]]))
            self.rec.log(
                f"{root}/solution_{index}",
                rr.LineStrips2D([line], colors=colour, radii=_PT(1.25)),
                rr.Points2D(
                    line,
                    colors=[FAILED if b else FRONT for b in np.asarray(bad)[ok]],
                    radii=_PT(3.0),
                ),
                static=True,
            )
            colours += [FAILED if b else FRONT for b in np.asarray(bad)[ok]]
            entries.append((f"#{index} {_STAGE_WORDS.get(stage, stage)}", colour))
            if ok.any():
                word, mark = self.word(index) if index in self.outcomes else ("", colour)
                text = f"#{index} {word}".strip()
                marks.append((float(xs[ok][-1]), float(ys[ok][-1]), text, mark))
        self._draw_marks(root, frame, marks)
        entries.append((f"{spec.get('step') or 'step'}: constraints met", FRONT))
        if any(c == FAILED for c in colours):
            entries.append(("constraints violated", FAILED))
        self._legend(root, frame, entries)
        self._drawn[f"steps/{key}"].legend = tuple(t for t, _ in entries)

    # -- blueprint ----------------------------------------------------------------------------

    def blueprint_views(self) -> tuple[list[rrb.View], list[rrb.View]]:
        """(Pareto views, other views) of the charts drawn."""
        pareto = []
        for x, y in self.shown_pairs():
            key = f"pareto/{x}-{y}"
            if key in self._drawn:
                name = f"Pareto front: {self.axis(y).label} vs {self.axis(x).label}"
                pareto.append(self._view(key, name))
        others = []
        for key, name, *_ in self._convergence():
            if f"convergence/{key}" in self._drawn:
                others.append(self._view(f"convergence/{key}", name))
        for key, spec, _sols in self._steps():
            if f"steps/{key}" in self._drawn:
                name = f"{spec['label']} by {spec.get('step') or 'step'} (the solver's progress)"
                others.append(self._view(f"steps/{key}", name))
        return pareto, others

    def _view(self, key: str, name: str) -> rrb.Spatial2DView:
        drawn = self._drawn[key]
        x_range, y_range = drawn.frame.view_bounds(titles=True, legend=drawn.legend)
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
