"""x-y charts drawn as 2D geometry, for Rerun, which has no x-y plot view (its time-series view
always plots against the active timeline, and its 2D view has one scale and no axes).

A chart is a box `width` x 1 in chart units with data ranges mapped onto it: axis lines,
ticks at round numbers, tick labels, axis titles and a legend, so objectives of very different
sizes (a sum of moments 0-0.26 m against an angle sum 0-170 deg) fill the same box and read
with their names and units. Pure numpy (no Rerun calls): the sink logs the pieces.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

HEIGHT = 1.0  # every chart box is `width` x HEIGHT


def nice_step(span: float, ticks: int = 5) -> float:
    """A round step (1, 2 or 5 times a power of ten) giving about `ticks` ticks over `span`."""
    raw = span / max(ticks, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * power >= raw * 0.999:
            return m * power
    return 10.0 * power


def nice_range(
    lo: float, hi: float, ticks: int = 5, integer: bool = False
) -> tuple[float, float, np.ndarray]:
    """(low, high, tick values): the range widened outwards to whole steps."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = 0.0, 1.0
    if hi - lo <= 1e-12 * max(1.0, abs(hi), abs(lo)):
        pad = 0.5 if integer else max(abs(hi) * 0.1, 1e-9)
        lo, hi = lo - pad, hi + pad
    step = nice_step(hi - lo, ticks)
    if integer:
        step = max(1.0, round(step))
    low = math.floor(lo / step + 1e-9) * step
    high = math.ceil(hi / step - 1e-9) * step
    values = low + step * np.arange(round((high - low) / step) + 1)
    return low, high, values


def tick_text(value: float, step: float) -> str:
    """A tick label with as many decimals as the step needs."""
    if value == 0:
        return "0"
    if abs(value) >= 1e5 or step < 1e-4:
        return f"{value:.3g}"
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    if step * 10**decimals % 1 > 1e-6:  # 2.5 steps need one more
        decimals += 1
    return f"{value:.{decimals}f}"


@dataclass(frozen=True)
class Labels:
    """Text anchors in chart units (a label is drawn centred just below its anchor)."""

    positions: np.ndarray
    texts: list[str]


@dataclass(frozen=True)
class ChartFrame:
    """Data ranges of a chart and their ticks; `place` maps data into the box.

    Text has a fixed size on screen while the chart scales with its view, so offsets of labels
    are set from `px`, the pixels one chart unit takes in the view it is made for."""

    width: float
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    x_ticks: tuple[float, ...]
    y_ticks: tuple[float, ...]
    px: float = 450.0

    @property
    def line(self) -> float:
        return 16.0 / self.px  # a line of label text

    @property
    def char(self) -> float:
        return 7.5 / self.px  # a character of label text, roughly

    @property
    def tick(self) -> float:
        return 6.0 / self.px

    def place(self, xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        return np.column_stack(
            [(xy[:, 0] - x0) / (x1 - x0) * self.width, (xy[:, 1] - y0) / (y1 - y0) * HEIGHT]
        )

    def place_x(self, x: float) -> float:
        x0, x1 = self.x_range
        return (x - x0) / (x1 - x0) * self.width

    def _tick_places(self) -> tuple[np.ndarray, np.ndarray]:
        (x0, x1), (y0, y1) = self.x_range, self.y_range
        xs = (np.asarray(self.x_ticks) - x0) / (x1 - x0) * self.width
        ys = (np.asarray(self.y_ticks) - y0) / (y1 - y0) * HEIGHT
        return xs, ys

    def axes(self) -> list[np.ndarray]:
        """The box and the ticks, as line strips."""
        w, t = self.width, self.tick
        strips = [np.array([[0, 0], [w, 0], [w, HEIGHT], [0, HEIGHT], [0, 0]], float)]
        xs, ys = self._tick_places()
        strips += [np.array([[x, 0], [x, -t]]) for x in xs]
        strips += [np.array([[0, y], [-t, y]]) for y in ys]
        return strips

    def grid(self) -> list[np.ndarray]:
        """Faint lines at the inner ticks."""
        w = self.width
        xs, ys = self._tick_places()
        strips = [np.array([[x, 0], [x, HEIGHT]]) for x in xs[1:-1]]
        strips += [np.array([[0, y], [w, y]]) for y in ys[1:-1]]
        return strips

    def _texts(self) -> tuple[list[str], list[str]]:
        x_step, y_step = step_of(self.x_ticks), step_of(self.y_ticks)
        return (
            [tick_text(v, x_step) for v in self.x_ticks],
            [tick_text(v, y_step) for v in self.y_ticks],
        )

    def tick_labels(self) -> Labels:
        x_texts, y_texts = self._texts()
        xs, ys = self._tick_places()
        gap = 3.0 / self.px
        positions = [(x, -self.tick - gap) for x in xs]
        # a label is centred below its anchor: left of the axis by half its width, up half a line
        positions += [
            (-self.tick - 2 * gap - 0.5 * self.char * len(t), y + 0.5 * self.line)
            for y, t in zip(ys, y_texts, strict=True)
        ]
        return Labels(np.array(positions, float), x_texts + y_texts)

    def _below(self, lines: float) -> float:
        """y of an anchor `lines` text lines below the x tick labels."""
        return -self.tick - 3.0 / self.px - (1.1 + lines) * self.line

    def titles(self, x_title: str, y_title: str) -> Labels:
        """The x title centred under the tick labels, the y title above the y axis (starting
        at the left edge of the tick labels)."""
        y_text = f"↑ {y_title}"
        x_left = self.view_bounds()[0][0]
        return Labels(
            np.array(
                [
                    [0.5 * self.width, self._below(0.2)],
                    [x_left + 0.5 * self.char * len(y_text), HEIGHT + 1.5 * self.line],
                ]
            ),
            [f"{x_title} →", y_text],
        )

    def beside(self, xy: np.ndarray, text: str) -> np.ndarray:
        """An anchor that puts `text` just right of the point `xy` (chart units)."""
        x, y = float(xy[0]), float(xy[1])
        return np.array([x + 6.0 / self.px + 0.5 * self.char * len(text), y + 0.5 * self.line])

    def left_of(self, xy: np.ndarray, text: str) -> np.ndarray:
        """An anchor that puts `text` left of and just below the point `xy` (inside the box
        when the point is on its right edge; an end value goes above it, see `above_left`)."""
        x, y = float(xy[0]), float(xy[1])
        below = y - 0.2 * self.line if y - 1.2 * self.line >= 0 else y + 1.2 * self.line
        return np.array([x - 8.0 / self.px - 0.5 * self.char * len(text), below])

    def above_left(self, xy: np.ndarray, text: str, up: bool = True) -> np.ndarray:
        """An anchor that puts `text` above the point `xy` and ending at it (below it near
        the top of the box, or when `up` is false and there is room), never left of the box:
        an end value that is not cut off."""
        x, y = float(xy[0]), float(xy[1])
        half = 0.5 * self.char * len(text)
        room_up, room_down = y + 1.5 * self.line <= HEIGHT, y - 1.4 * self.line >= 0
        up = room_up and (up or not room_down)
        return np.array([max(x - half, half), y + 1.5 * self.line if up else y - 0.4 * self.line])

    def _legend_rows(self, texts: Sequence[str]) -> list[list[int]]:
        """Indices of the legend entries on each row: as many per row as fit the width."""
        widest = max((len(t) for t in texts), default=0) * self.char + 16.0 / self.px
        per_row = max(1, min(len(texts), int(self.width // max(widest, 1e-9))))
        idx = list(range(len(texts)))
        return [idx[i : i + per_row] for i in range(0, len(idx), per_row)]

    def legend(self, texts: Sequence[str]) -> Labels:
        """Legend anchors in rows under the x title, spread over the width (a coloured dot
        each, its text below it)."""
        positions = np.zeros((len(texts), 2))
        for r, row in enumerate(self._legend_rows(texts)):
            step = self.width / len(row)
            for k, i in enumerate(row):
                positions[i] = (step * (k + 0.5), self._below(1.6 + 1.9 * r))
        return Labels(positions, list(texts))

    def view_bounds(
        self, titles: bool = True, legend: Sequence[str] = ()
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """(x range, y range) of the 2D view showing this chart with its titles and legend, in
        view coordinates (the chart is drawn y up under a y-flip: the view's y is minus the
        chart's)."""
        x_texts, y_texts = self._texts()
        left = self.tick + 8.0 / self.px + self.char * max(len(t) for t in y_texts)
        right = 0.5 * self.char * len(x_texts[-1]) + 4.0 / self.px
        top = HEIGHT + (1.7 if titles else 0.6) * self.line
        rows = len(self._legend_rows(legend)) if legend else 0
        lines = 1.6 + 1.9 * rows if rows else (1.9 if titles else 0.3)
        bottom = -self._below(lines)
        return (-left, self.width + right), (-top, bottom)


def chart_frame(
    xs: np.ndarray,
    ys: np.ndarray,
    width: float,
    *,
    px: float = 450.0,
    x_integer: bool = False,
    y_integer: bool = False,
    ticks: int = 5,
) -> ChartFrame:
    """The frame that shows every (x, y) given, with round limits."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    x_lo, x_hi = (float(xs.min()), float(xs.max())) if len(xs) else (0.0, 1.0)
    y_lo, y_hi = (float(ys.min()), float(ys.max())) if len(ys) else (0.0, 1.0)
    x0, x1, xt = nice_range(x_lo, x_hi, ticks, integer=x_integer)
    y0, y1, yt = nice_range(y_lo, y_hi, ticks, integer=y_integer)
    return ChartFrame(width, (x0, x1), (y0, y1), tuple(map(float, xt)), tuple(map(float, yt)), px)


def step_of(ticks: Sequence[float]) -> float:
    """The step between ticks."""
    return float(ticks[1] - ticks[0]) if len(ticks) > 1 else 1.0
