"""Per-step telemetry as sparklines under the per-segment rows, on the same time axis.

One trace per :class:`~dqaf_tui.analysis.traces.StepTrace` (arm speed, hand closure,
joint-limit margin, jerk level), two rows high: each column is a bar of 16 levels
(block characters ``▁..█`` in two stacked cells) of the steps that fall in it
(:func:`~dqaf_tui.analysis.traces.binned`), scaled to the trace's range. Colour says
which side of the metric's threshold a column is on: arm speed dim below the still
threshold; hand closure cyan when closed, blue when open, yellow inside the chatter
band (where the state does not change); joint-limit margin red inside the saturation
margin. A threshold line is drawn ``┈`` where no bar covers it.

The evidence windows of each trace's metric are shaded (red: exceeded, brown: near)
and the selected evidence's window is tinted across every trace, as on the progress
trace above. The gutter names each trace and its threshold. Columns map time exactly
as the progress trace and the metric rows do (:mod:`.timeline`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from rich.text import Text
from textual.strip import Strip
from textual.widget import Widget

from dqaf_tui.analysis.traces import StepTrace, binned
from dqaf_tui.widgets.strips import LineCache
from dqaf_tui.widgets.timeline import GUTTER, column_of, gutter, plot_width, runs, time_axis

_LEVELS = " ▁▂▃▄▅▆▇█"
ROWS_PER_TRACE = 2
_SHADE = {"exceed": "on #3b1418", "near": "on #3a3212"}
_HIGHLIGHT = "on #4a3500"
_LINE = "┈"

Window = tuple[str, float, float, str]
"""(metric, t_start, t_end, status) of one evidence window."""


def _colour(trace: StepTrace, v: float) -> str:
    """The bar colour of a column of value ``v`` (module docstring)."""
    if trace.metric == "static_fraction":
        return "dim cyan" if trace.lines and v < trace.lines[0] else "bold cyan"
    if trace.metric == "gripper_chatter":
        if trace.band is None:
            return "cyan"
        lo, hi = trace.band
        return "bold cyan" if v > hi else ("blue" if v < lo else "bold yellow")
    if trace.metric == "action_saturation":
        return "bold red" if trace.lines and v < trace.lines[0] else "green"
    return "magenta"


def _units(trace: StepTrace, v: float) -> float:
    """``v`` in sixteenths of the trace's height (0..16)."""
    span = trace.hi - trace.lo
    if not np.isfinite(v) or span <= 0:
        return 0.0
    return float(np.clip((v - trace.lo) / span, 0.0, 1.0)) * 8 * ROWS_PER_TRACE


def trace_rows(trace: StepTrace, duration: float, width: int,
               background: Sequence[str]) -> list[list[tuple[str, str]]]:
    """The cells (character, style) of ``trace``'s rows, top row first, on ``width``
    columns; ``background[c]`` the shading of column ``c``."""
    values = binned(trace, duration, width)
    line_units = [_units(trace, lv) for lv in trace.lines]
    rows: list[list[tuple[str, str]]] = []
    for r in range(ROWS_PER_TRACE):
        base = 8 * (ROWS_PER_TRACE - 1 - r)
        cells = []
        for c in range(width):
            v = float(values[c])
            bg = background[c]
            if not np.isfinite(v):
                cells.append((" ", bg))
                continue
            level = round(min(8.0, max(0.0, _units(trace, v) - base)))
            if level == 0 and any(base <= u < base + 8 for u in line_units):
                cells.append((_LINE, f"dim white {bg}".strip()))
            else:
                cells.append((_LEVELS[level], f"{_colour(trace, v)} {bg}".strip()))
        rows.append(cells)
    return rows


class TelemetryTraces(Widget):
    """Per-step sparklines of one episode (see module docstring).

    Drawn line by line from strips built once per change of data, highlight or size."""

    DEFAULT_CSS = """
    TelemetryTraces { height: 9; }
    """

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._traces: list[StepTrace] = []
        self._duration = 0.0
        self._windows: list[Window] = []
        self._highlight: tuple[float, float] | None = None
        self._message = "no per-step telemetry"
        self._rows_for = 4
        self._lines = LineCache(self, self.lines)

    @property
    def traces(self) -> list[StepTrace]:
        return list(self._traces)

    def show(self, traces: Sequence[StepTrace], duration: float,
             windows: Sequence[Window] = ()) -> None:
        """Draw ``traces`` on ``[0, duration]`` with the evidence ``windows`` shaded."""
        self._traces = list(traces)
        self._duration = max(float(duration), 1e-6)
        self._windows = list(windows)
        self._message = "no per-step telemetry" if not traces else ""
        self._resize(len(self._traces))
        self._lines.invalidate()
        self.refresh()

    def show_message(self, message: str) -> None:
        """No traces, ``message`` instead (loading, or why there are none)."""
        self._traces = []
        self._message = message
        self._lines.invalidate()
        self.refresh()

    def _resize(self, n: int) -> None:
        """Two rows per trace and the axis: a new layout only when ``n`` changes."""
        if n and n != self._rows_for:
            self._rows_for = n
            self.styles.height = n * ROWS_PER_TRACE + 1 + self.styles.gutter.height

    def set_highlight(self, window: tuple[float, float] | None) -> None:
        """Tint the columns of ``window`` (t_start, t_end), or clear it with None."""
        if window != self._highlight:
            self._highlight = window
            self._lines.invalidate()
            self.refresh()

    def render_line(self, y: int) -> Strip:
        return self._lines.line(y)

    def _background(self, metric: str, width: int) -> list[str]:
        bg = [""] * width
        rank = {"": 0, _SHADE["near"]: 1, _SHADE["exceed"]: 2}
        for m, t0, t1, status in self._windows:
            shade = _SHADE.get(status)
            if m != metric or shade is None:
                continue
            a, b = (column_of(t, self._duration, width) for t in (t0, t1))
            for c in range(a, max(a, b - 1) + 1 if b > a else a + 1):
                if rank[shade] > rank.get(bg[c], 0):
                    bg[c] = shade
        if self._highlight is not None:
            a, b = (column_of(t, self._duration, width) for t in self._highlight)
            for c in range(a, b + 1):
                bg[c] = _HIGHLIGHT
        return bg

    def lines(self, total_width: int, height: int) -> list[Text]:
        """Two rows per trace, then the time axis, for a content area ``total_width``
        x ``height``."""
        width = plot_width(total_width)
        if not self._traces:
            return [Text(" " * GUTTER) + Text(self._message.center(width), style="dim italic")]
        out: list[Text] = []
        for trace in self._traces:
            rows = trace_rows(trace, self._duration, width,
                              self._background(trace.metric, width))
            unit = f" {trace.unit}" if trace.unit else ""
            labels = (Text(trace.name, style="bold") + Text(unit, style="dim"),
                      Text(trace.legend, style="dim"))
            for label, cells in zip(labels, rows, strict=False):
                out.append(gutter(label) + runs(cells))
        out.append(Text(" " * GUTTER) + time_axis(self._duration, width))
        return out
