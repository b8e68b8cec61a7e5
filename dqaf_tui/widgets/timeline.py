"""The shared time axis: the trace plot and the metric rows line up column for column.

Both widgets keep a left gutter of :data:`GUTTER` cells for labels; the rest of the
width maps ``[0, duration]`` seconds onto columns, so a segment's cells sit under the
part of the progress trace recorded at the same time.
"""

from __future__ import annotations

from rich.text import Text

GUTTER = 22
"""Label columns left of every time axis."""

STATUS_STYLES = {"ok": "green", "near": "yellow", "exceed": "bold red", "info": "cyan"}
"""Colour of a segment / evidence status (``info``: an idle end, for curation)."""


def plot_width(total: int) -> int:
    """Columns left for the time axis in a widget ``total`` columns wide."""
    return max(8, total - GUTTER)


def column_of(t: float, duration: float, width: int) -> int:
    """The column (0-based, clamped) of time ``t`` on an axis of ``width`` columns."""
    if duration <= 0 or width <= 0:
        return 0
    return min(width - 1, max(0, int(t / duration * width)))


def time_axis(duration: float, width: int) -> Text:
    """A tick line under a plot: ``0s`` at the left, then a tick every few seconds."""
    line = [" "] * width
    if duration <= 0:
        return Text("".join(line))
    step = next((s for s in (1, 2, 5, 10, 15, 30, 60, 120, 300)
                 if duration / s * 6 <= width), 600)
    t = 0.0
    while t <= duration + 1e-9:
        label = f"{t:g}s"
        col = column_of(t, duration, width)
        if col + len(label) <= width and all(c == " " for c in line[col:col + len(label)]):
            line[col:col + len(label)] = list(label)
        t += step
    return Text("".join(line), style="dim")


def runs(cells: list[tuple[str, str]]) -> Text:
    """Cells ``(character, style)`` as one Text with a span per run of equal style:
    a plot row has hundreds of cells but a handful of runs, and rendering cost grows
    with the number of spans."""
    text = Text()
    start = 0
    for i in range(1, len(cells) + 1):
        if i == len(cells) or cells[i][1] != cells[start][1]:
            text.append("".join(c for c, _ in cells[start:i]), style=cells[start][1])
            start = i
    return text


def gutter(label: str | Text, style: str = "") -> Text:
    """A label cut or padded to exactly :data:`GUTTER` - 1 cells, then a space."""
    text = label.copy() if isinstance(label, Text) else Text(label, style=style)
    text.truncate(GUTTER - 1, overflow="ellipsis", pad=True)
    text.append(" ")
    return text
