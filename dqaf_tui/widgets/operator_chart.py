"""The score chart of the operator progress screen, drawn in Braille.

Episode number (1..n, left to right) against quality score (0-10, bottom to top): one
dot per episode's score, and a line through the 5-episode rolling average (drawn with
the progress trace's :func:`~dqaf_tui.widgets.progress_trace.braille_curve`, the score
scaled to its 0-100 range). A narrow gutter labels 10, 5 and 0; the last line numbers
the episodes.
"""

from __future__ import annotations

from collections.abc import Sequence

from rich.text import Text
from textual.widget import Widget

from dqaf_tui.widgets.progress_trace import _DOTS, braille_curve
from dqaf_tui.widgets.timeline import runs

LABEL_WIDTH = 4
MAX_SCORE = 10.0
LINE_STYLE = "bold cyan"
DOT_STYLE = "yellow"


def dot_column(i: int, n: int, width: int) -> int:
    """The Braille dot column (0 .. 2 * width - 1) of episode ``i`` (0-based) of ``n``."""
    return 0 if n < 2 else round(i / (n - 1) * (2 * width - 1))


def score_dots(scores: Sequence[float | None], width: int, rows: int) -> list[list[int]]:
    """Dot bits per cell ``[row][column]``: one dot per score."""
    cells = [[0] * width for _ in range(rows)]
    dots_y = rows * 4
    for i, score in enumerate(scores):
        if score is None:
            continue
        x = dot_column(i, len(scores), width)
        y = round((1.0 - min(MAX_SCORE, max(0.0, score)) / MAX_SCORE) * (dots_y - 1))
        cells[y // 4][x // 2] |= _DOTS[x % 2][y % 4]
    return cells


def rolling_line(averages: Sequence[float | None], width: int, rows: int,
                 ) -> list[list[int]]:
    """Dot bits of the line through the rolling averages (none for fewer than two)."""
    points = [(float(i), 100.0 * a / MAX_SCORE) for i, a in enumerate(averages)
              if a is not None]
    if len(averages) < 2 or not points:
        return [[0] * width for _ in range(rows)]
    return braille_curve(points, float(len(averages) - 1), width, rows)


def episode_axis(n: int, width: int) -> str:
    """Episode numbers under the plot: 1, n and a few in between, never overlapping."""
    line = [" "] * width
    step = next((s for s in (1, 2, 5, 10, 20, 50, 100, 200, 500)
                 if n / s * 5 <= width), 1000)
    numbers = [1, *range(step, n, step), n] if n > 1 else [1]
    for number in sorted(set(numbers), key=lambda v: (v != n, v != 1, v)):
        label = str(number)
        col = min(width - len(label), dot_column(number - 1, n, width) // 2)
        lo, hi = max(0, col - 1), min(width, col + len(label) + 1)
        if all(c == " " for c in line[lo:hi]):
            line[col:col + len(label)] = list(label)
    return "".join(line)


class OperatorChart(Widget):
    """Scores and their rolling average per episode (see module docstring)."""

    DEFAULT_CSS = """
    OperatorChart { height: 5; }
    """

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._scores: list[float | None] = []
        self._averages: list[float | None] = []

    def show(self, scores: Sequence[float | None], averages: Sequence[float | None]) -> None:
        """Draw ``scores`` and their rolling ``averages`` (one of each per episode)."""
        self._scores, self._averages = list(scores), list(averages)
        self.refresh()

    def render(self) -> Text:
        width = max(8, self.size.width - LABEL_WIDTH)
        rows = max(2, self.size.height - 1)
        if not self._scores:
            return Text("no scores yet", style="dim italic")
        dots = score_dots(self._scores, width, rows)
        line = rolling_line(self._averages, width, rows)
        labels = {0: "10", rows // 2: "5", rows - 1: "0"}
        out = []
        for r in range(rows):
            cells = []
            for c in range(width):
                bits = dots[r][c] | line[r][c]
                style = LINE_STYLE if line[r][c] else DOT_STYLE
                cells.append((chr(0x2800 + bits) if bits else " ", style))
            label = Text(labels.get(r, "").rjust(LABEL_WIDTH - 2) + " ┤", style="dim")
            out.append(label + runs(cells))
        axis = Text(" " * LABEL_WIDTH + episode_axis(len(self._scores), width), style="dim")
        return Text("\n").join([*out, axis])
