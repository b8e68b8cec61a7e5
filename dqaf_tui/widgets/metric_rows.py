"""Telemetry per segment: one row per metric, one coloured cell run per 2.5 s segment.

The gutter shows the whole take's value against its own threshold (red when above), as the
border title says: the segments are judged against the segment thresholds. Each
segment's cells are a block whose height is the segment value relative to the
segment threshold (a full block at 4/3 of it or more), coloured by the segment's status:
green ok, yellow near, red exceed; a dot where the metric is undefined. Cells sit on the
same time axis as the progress trace above them (:mod:`.timeline`).
"""

from __future__ import annotations

from rich.text import Text
from textual.strip import Strip
from textual.widget import Widget

from dqaf_tui.analysis.metrics import texts_of
from dqaf_tui.report import Assessment
from dqaf_tui.widgets.strips import LineCache
from dqaf_tui.widgets.timeline import STATUS_STYLES, column_of, gutter, plot_width, runs

_BLOCKS = "▁▂▃▄▅▆▇█"
_RANK = {"ok": 0, "near": 1, "exceed": 2}


def _num(x: float | None) -> str:
    """At most 5 characters: 0.021, 7.1, 12.3, 250."""
    if x is None:
        return "–"
    return f"{x:.3g}" if abs(x) < 1000 else f"{x:.0f}"


def _block(value: float | None, theta: float | None) -> str:
    if value is None:
        return "·"
    if not theta or theta <= 0:
        return _BLOCKS[3]
    level = round(min(value / theta, 4 / 3) * 6)
    return _BLOCKS[min(len(_BLOCKS) - 1, max(0, level - 1))]


def metric_line(a: Assessment, name: str, width: int) -> Text:
    """The row of metric ``name``: gutter, then ``width`` cells of segments."""
    value = a.metrics.get(name)
    theta = a.thresholds.values.get(name)
    over = value is not None and theta is not None and value > theta
    label = Text(f"{texts_of(name).short:<10}")
    label.append(f"{_num(value):>5}", style="bold red" if over else "bold")
    label.append(f"/{_num(theta)}", style="dim")
    line = gutter(label)
    duration = a.episode.duration_s or (a.segments[-1].t_end if a.segments else 0.0)
    seg_theta = a.thresholds.segment_values.get(name, theta)
    cells: list[tuple[str, str] | None] = [None] * width
    for seg in a.segments:
        status = seg.status.get(name, "ok")
        v = seg.metrics.get(name)
        first = column_of(seg.t_start, duration, width)
        last = max(first, column_of(seg.t_end, duration, width) - 1)
        if last - first >= 2:
            last -= 1  # a gap between segments that are wide enough
        for c in range(first, last + 1):
            old = cells[c]
            if old is None or _RANK[status] > _RANK[old[1]]:
                cells[c] = (_block(v, seg_theta), status)
    return line + runs([(" ", "") if cell is None else
                        (cell[0], "dim" if cell[0] == "·" else STATUS_STYLES[cell[1]])
                        for cell in cells])


class MetricRows(Widget):
    """Per-segment telemetry of one assessment (see module docstring).

    Drawn line by line from strips built once per assessment and size."""

    DEFAULT_CSS = """
    MetricRows { height: 5; }
    """

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._assessment: Assessment | None = None
        self._lines = LineCache(self, self.lines)

    def show(self, assessment: Assessment | None) -> None:
        """Draw ``assessment``; the height changes (a new layout) only when the number
        of metrics does."""
        self._assessment = assessment
        rows = max(1, len(assessment.metrics) if assessment else 1)
        self.styles.height = rows + self.styles.gutter.height
        self._lines.invalidate()
        self.refresh()

    def lines(self, width: int, height: int) -> list[Text]:
        """The rows for a content area ``width`` x ``height`` (one per metric)."""
        a = self._assessment
        if a is None or not a.metrics:
            return [Text("no telemetry metrics", style="dim italic")]
        return [metric_line(a, name, plot_width(width)) for name in a.metrics]

    def render_line(self, y: int) -> Strip:
        return self._lines.line(y)
