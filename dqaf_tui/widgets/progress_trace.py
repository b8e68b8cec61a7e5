"""The semantic progress trace: task progress (0-100 %) over time, drawn in Braille.

Horizontal bands mark the plan's subtasks (subtask k covers progress
``[100 (k-1) / L, 100 k / L]``), labelled in the gutter; the curve goes through every
update of the trace (linear between updates). Columns at an anomalous update are red;
a highlighted time window (the selected evidence) gets a tinted background. The same
widget draws the live trace while an episode is recorded.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from rich.text import Text
from textual.strip import Strip
from textual.widget import Widget

from dqaf_tui.widgets.strips import LineCache
from dqaf_tui.widgets.timeline import GUTTER, column_of, gutter, plot_width, runs, time_axis

# Braille dot bits by (column in cell, row in cell): U+2800 + sum of bits.
_DOTS = ((0x01, 0x02, 0x04, 0x40), (0x08, 0x10, 0x20, 0x80))
_BANDS = ("on #1d2430", "on #141a22")
_HIGHLIGHT = "on #4a3500"


def _interpolate(points: Sequence[tuple[float, float]], t: float) -> float | None:
    """Progress at ``t`` (linear between updates; None outside the trace)."""
    if not points or t < points[0][0] or t > points[-1][0]:
        return None
    for (t0, p0), (t1, p1) in pairwise(points):
        if t0 <= t <= t1:
            return p0 if t1 == t0 else p0 + (p1 - p0) * (t - t0) / (t1 - t0)
    return points[-1][1]


def braille_curve(points: Sequence[tuple[float, float]], duration: float, width: int,
                  rows: int) -> list[list[int]]:
    """Dot bits per cell ``[row][column]`` of the curve through ``points``."""
    cells = [[0] * width for _ in range(rows)]
    dots_y = rows * 4
    prev: int | None = None
    for x in range(width * 2):
        t = (x + 0.5) / (width * 2) * duration
        p = _interpolate(points, t)
        if p is None:
            prev = None
            continue
        y = round((1.0 - min(100.0, max(0.0, p)) / 100.0) * (dots_y - 1))
        lo, hi = (y, y) if prev is None else (min(prev, y), max(prev, y))
        for yy in range(lo, hi + 1):
            cells[yy // 4][x // 2] |= _DOTS[x % 2][yy % 4]
        prev = y
    return cells


class ProgressTrace(Widget):
    """Progress over time with subtask bands (see module docstring).

    Drawn line by line from strips built once per change of data, highlight or size."""

    DEFAULT_CSS = """
    ProgressTrace { height: 7; }
    """

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._points: list[tuple[float, float]] = []
        self._duration = 0.0
        self._plan: list[str] = []
        self._anomalies: list[float] = []
        self._highlight: tuple[float, float] | None = None
        self._empty = "no semantic trace"
        self._lines = LineCache(self, self.lines)

    def show(self, points: Sequence[tuple[float, float]], duration: float,
             plan: Sequence[str] = (), anomalies: Sequence[float] = (),
             empty: str = "no semantic trace") -> None:
        """Draw ``points`` [(t, progress)] on ``[0, duration]`` with ``plan`` bands."""
        self._points = sorted((float(t), float(p)) for t, p in points)
        last = self._points[-1][0] if self._points else 0.0
        self._duration = max(float(duration), last, 1e-6)
        self._plan = list(plan)
        self._anomalies = list(anomalies)
        self._empty = empty
        self._lines.invalidate()
        self.refresh()

    def set_highlight(self, window: tuple[float, float] | None) -> None:
        """Tint the columns of ``window`` (t_start, t_end), or clear it with None."""
        if window != self._highlight:
            self._highlight = window
            self._lines.invalidate()
            self.refresh()

    def _band(self, row: int, rows: int) -> int:
        if not self._plan:
            return 0
        centre = 100.0 * (rows - row - 0.5) / rows
        return min(len(self._plan) - 1, int(centre / (100.0 / len(self._plan))))

    def _labels(self, rows: int) -> dict[int, str]:
        """Gutter label per row: each band's name on its middle row."""
        if not self._plan:
            return {rows // 2: "progress"}
        by_band: dict[int, list[int]] = {}
        for r in range(rows):
            by_band.setdefault(self._band(r, rows), []).append(r)
        return {rs[len(rs) // 2]: f"{b + 1} {self._plan[b]}" for b, rs in by_band.items()}

    def render_line(self, y: int) -> Strip:
        return self._lines.line(y)

    def lines(self, total_width: int, height: int) -> list[Text]:
        """The plot rows then the time axis, for a content area ``total_width`` x
        ``height``."""
        width = plot_width(total_width)
        rows = max(2, height - 1)
        if not self._points:
            blank = Text(" " * GUTTER) + Text(self._empty.center(width), style="dim italic")
            return [*(Text("") for _ in range(rows // 2)), blank]
        cells = braille_curve(self._points, self._duration, width, rows)
        red = {column_of(t, self._duration, width) for t in self._anomalies}
        lit: set[int] = set()
        if self._highlight is not None:
            a = column_of(self._highlight[0], self._duration, width)
            b = column_of(self._highlight[1], self._duration, width)
            lit = set(range(a, b + 1))
        labels = self._labels(rows)
        lines = []
        for r in range(rows):
            bg = _BANDS[self._band(r, rows) % 2] if self._plan else ""
            row: list[tuple[str, str]] = []
            for c in range(width):
                bits = cells[r][c]
                fg = "bold red" if c in red and bits else "bold cyan"
                row.append((chr(0x2800 + bits) if bits else " ",
                            f"{fg} {_HIGHLIGHT if c in lit else bg}".strip()))
            lines.append(gutter(labels.get(r, ""), style="dim") + runs(row))
        axis = Text(" " * GUTTER) + time_axis(self._duration, width)
        return [*lines, axis]
