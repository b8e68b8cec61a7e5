"""The evidence table: one row per evidence item, worst first (for a take that cannot be
judged, the item that says why); the cursor selects one.

The status reads ``exceed major`` for a major item, ``exceed``, ``near`` or ``info``
(an idle lead-in or lead-out, with its duration) otherwise; ``info`` rows come last.

Moving the cursor (keys, mouse click) posts :class:`EvidenceTable.Selected` with the
item, so the screen can show its detail and tint its time window on the trace.
Filling the table puts the cursor on the worst item without a message: the screen
draws that item's detail along with the rest of the episode.

The table is redrawn for every episode the operator steps to, so it draws its lines
itself (Textual's line API) in the look of Textual's ``DataTable`` (header, zebra
rows, row cursor, hover) instead of being one: a ``DataTable`` lays out every cell
through Rich on each change, which made it the dearest widget of the episode screen.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

from rich.cells import cell_len
from rich.segment import Segment
from rich.style import Style
from rich.text import Text
from textual import events
from textual.binding import Binding, BindingType
from textual.geometry import Size
from textual.message import Message
from textual.scroll_view import ScrollView
from textual.strip import Strip

from dqaf_tui.analysis.metrics import texts_of
from dqaf_tui.report import Assessment, Evidence
from dqaf_tui.widgets.strips import text_segments
from dqaf_tui.widgets.timeline import STATUS_STYLES

MAX_ROWS = 8
COLUMNS = ("id", "metric", "status", "value / θ", "window", "sub")
CELL_PADDING = 1
_ORDER = {"exceed": 0, "near": 1, "ok": 2, "info": 3}
_SEVERITY = {"major": 0, "minor": 1}


def _value(e: Evidence) -> str:
    if e.value is None:
        return ""
    if e.status == "info":
        return f"{e.value:.1f} s"
    if e.threshold is None:
        return f"{e.value:.3g}"
    return f"{e.value:.3g} > {e.threshold:.3g}" if e.value > e.threshold \
        else f"{e.value:.3g} ≤ {e.threshold:.3g}"


def ordered(evidence: list[Evidence]) -> list[Evidence]:
    """Why a take cannot be judged (``unusable_recording``) first, then exceeded before
    near, major before minor, then by time."""
    return sorted(evidence, key=lambda e: (e.metric != "unusable_recording",
                                           _ORDER[e.status], _SEVERITY[e.severity],
                                           e.t_start, e.id))


@lru_cache(maxsize=1024)
def _meta(row: int, column: int, out_of_bounds: bool = False) -> Style:
    """The style meta of a cell (DataTable's): the mouse finds its row by it."""
    meta: dict[str, object] = {"row": row, "column": column}
    if out_of_bounds:
        meta["out_of_bounds"] = True
    return Style.from_meta(meta)


def evidence_cells(e: Evidence) -> tuple[Text, ...]:
    """The cells of ``e``'s row, in :data:`COLUMNS` order."""
    label = f"{e.status} major" if e.severity == "major" else e.status
    return (Text(e.id), Text(texts_of(e.metric).short),
            Text(label, style=STATUS_STYLES[e.status]), Text(_value(e)),
            Text(f"{round(e.t_start, 1):g}–{round(e.t_end, 1):g}s"),
            Text("" if e.subtask is None else str(e.subtask)))


class EvidenceTable(ScrollView, can_focus=True):
    """Evidence of one assessment (see module docstring). Line 0 is the header; the
    rows below it scroll when there are more than fit."""

    # DataTable's keys for a row cursor: up/down move it, page up/down move it a page,
    # ctrl+home/end to the first/last row; home/end (and left/right, inherited) scroll
    # sideways.
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("up", "cursor_up", "Cursor up", show=False),
        Binding("down", "cursor_down", "Cursor down", show=False),
        Binding("pageup", "page_up", "Page up", show=False),
        Binding("pagedown", "page_down", "Page down", show=False),
        Binding("ctrl+home", "first", "Top", show=False),
        Binding("ctrl+end", "last", "Bottom", show=False),
        Binding("home", "leftmost", "Home", show=False),
        Binding("end", "rightmost", "End", show=False),
    ]

    COMPONENT_CLASSES: ClassVar[set[str]] = {
        "evidence-table--header", "evidence-table--cursor", "evidence-table--hover",
        "evidence-table--even-row", "evidence-table--odd-row",
    }

    # The colours of Textual's DataTable, so the table looks as it did when it was one.
    DEFAULT_CSS = """
    EvidenceTable {
        background: $surface;
        color: $foreground;
        &:focus {
            background-tint: $foreground 5%;
            & > .evidence-table--cursor {
                background: $block-cursor-background;
                color: $block-cursor-foreground;
                text-style: $block-cursor-text-style;
            }
            & > .evidence-table--header {
                background-tint: $foreground 5%;
            }
        }
        &:dark > .evidence-table--even-row {
            background: $surface-darken-1 40%;
        }
        & > .evidence-table--header {
            text-style: bold;
            background: $panel;
            color: $foreground;
        }
        &:ansi > .evidence-table--header {
            background: ansi_bright_blue;
            color: ansi_default;
        }
        & > .evidence-table--even-row {
            background: $surface-lighten-1 50%;
        }
        & > .evidence-table--cursor {
            background: $block-cursor-blurred-background;
            color: $block-cursor-blurred-foreground;
            text-style: $block-cursor-blurred-text-style;
        }
        & > .evidence-table--hover {
            background: $block-hover-background;
        }
    }
    """

    @dataclass
    class Selected(Message):
        evidence: Evidence | None

    def __init__(self, *, id: str | None = None, classes: str | None = None,
                 max_rows: int = MAX_ROWS) -> None:
        super().__init__(id=id, classes=classes)
        self.max_rows = max_rows
        """Rows shown at most (the others scroll)."""
        self._items: list[Evidence] = []
        self._cells: list[tuple[Text, ...]] = []
        self._widths: list[int] = [cell_len(c) for c in COLUMNS]
        self.cursor_row = 0
        self.hover_row: int | None = None
        self._lines: dict[int, Strip] = {}
        self._lines_key: tuple[object, ...] | None = None

    @property
    def row_count(self) -> int:
        return len(self._items)

    @property
    def selected(self) -> Evidence | None:
        """The item under the cursor (None when the table is empty)."""
        return self._items[self.cursor_row] if self._items else None

    def show(self, assessment: Assessment | None) -> None:
        """Fill the table; the cursor goes to the worst item (:attr:`selected`). No
        :class:`Selected` is posted for it: the caller draws it with the rest, in the
        same frame; moving the cursor afterwards posts one."""
        self._items = ordered(assessment.evidence) if assessment else []
        self._cells = [evidence_cells(e) for e in self._items]
        self._widths = [max([cell_len(label), *(c[i].cell_len for c in self._cells)])
                        for i, label in enumerate(COLUMNS)]
        self.cursor_row, self.hover_row = 0, None
        # A fixed height (header + rows, at most max_rows): no layout pass to find it.
        self.styles.height = (min(self.max_rows, len(self._items)) + 1
                              + self.styles.gutter.height)
        width = sum(self._widths) + 2 * CELL_PADDING * len(COLUMNS)
        self.virtual_size = Size(width, len(self._items) + 1)
        self.scroll_to(0, 0, animate=False)
        self._changed()

    # ---- the cursor ---------------------------------------------------------------

    def move_cursor(self, row: int, scroll: bool = True) -> None:
        """Put the cursor on ``row`` (clamped) and post its item; with ``scroll``,
        scroll the least that brings the row into view."""
        if not self._items:
            return
        row = max(0, min(len(self._items) - 1, row))
        if row == self.cursor_row:
            return
        self.cursor_row = row
        if scroll:
            top, page = round(self.scroll_y), self._page()
            if row < top:
                self.scroll_to(y=row, animate=False)
            elif row >= top + page:
                self.scroll_to(y=row - page + 1, animate=False)
        self._changed()
        self.post_message(self.Selected(self.selected))

    def _page(self) -> int:
        """Rows visible below the header."""
        return max(1, self.scrollable_content_region.height - 1)

    def action_cursor_up(self) -> None:
        self._keyboard(self.cursor_row - 1)

    def action_cursor_down(self) -> None:
        self._keyboard(self.cursor_row + 1)

    def action_page_up(self) -> None:
        page = self._page()
        self.scroll_relative(y=-page, animate=False)
        self._keyboard(self.cursor_row - page, scroll=False)

    def action_page_down(self) -> None:
        page = self._page()
        self.scroll_relative(y=page, animate=False, force=True)
        self._keyboard(self.cursor_row + page, scroll=False)

    def action_first(self) -> None:
        self._keyboard(0)

    def action_last(self) -> None:
        self._keyboard(len(self._items) - 1)

    def action_leftmost(self) -> None:
        self._set_hover(None)
        self.scroll_x = 0

    def action_rightmost(self) -> None:
        self._set_hover(None)
        self.scroll_x = self.max_scroll_x

    def _keyboard(self, row: int, scroll: bool = True) -> None:
        self._set_hover(None)  # as DataTable: keys hide the mouse's hover row
        self.move_cursor(row, scroll)

    @staticmethod
    def _row_at(event: events.MouseEvent) -> int | None:
        """The row under the mouse, from the cell's style meta (None on the header)."""
        row = event.style.meta.get("row")
        return row if isinstance(row, int) and row >= 0 else None

    def on_click(self, event: events.Click) -> None:
        row = self._row_at(event)
        if row is not None:
            self.move_cursor(row)

    def on_mouse_move(self, event: events.MouseMove) -> None:
        self._set_hover(self._row_at(event))

    def on_leave(self, event: events.Leave) -> None:
        self._set_hover(None)

    def _set_hover(self, row: int | None) -> None:
        if row != self.hover_row:
            self.hover_row = row
            self._changed()

    # ---- drawing --------------------------------------------------------------------

    def _changed(self) -> None:
        self._lines_key = None
        self.refresh()

    def render_line(self, y: int) -> Strip:
        """Line ``y`` of the widget: the header on line 0, then the scrolled rows."""
        width = self.size.width
        key = (width, self.visual_style, self.has_focus, self.app.current_theme.name)
        if key != self._lines_key:
            self._lines, self._lines_key = {}, key
        row = -1 if y == 0 else y - 1 + round(self.scroll_y)
        line = self._lines.get(row)
        if line is None:
            line = self._lines[row] = self._line(row, width)
        x = round(self.scroll_x)
        return line.crop(x, x + width) if x else line

    def _line(self, row: int, width: int) -> Strip:
        """The full line of ``row`` (-1: the header), composed as DataTable composes
        a row: each cell padded on the row's style, the cursor's colour over the
        cell's, each cell's (row, column) in its style meta for the mouse."""
        base = self.rich_style
        if row < 0:
            cells: tuple[Text, ...] = tuple(Text(c) for c in COLUMNS)
            row_style = self.get_component_styles("evidence-table--header").rich_style
        elif row < len(self._cells):
            cells = self._cells[row]
            parity = "odd" if row % 2 else "even"
            row_style = self.get_component_styles(f"evidence-table--{parity}-row").rich_style
        else:
            return Strip.blank(width, base)
        over = Style()
        if row >= 0 and row == self.hover_row:
            over += self.get_component_rich_style("evidence-table--hover")
        if row >= 0 and row == self.cursor_row:
            over += self.get_component_rich_style("evidence-table--cursor")
        post = Style.from_color(color=over.color)
        pad = " " * CELL_PADDING
        segments: list[Segment] = []
        console = self.app.console
        for column, (cell, cell_width) in enumerate(zip(cells, self._widths, strict=True)):
            pre = row_style + _meta(row, column) + over
            segments.append(Segment(pad, pre + post))
            for s in text_segments(cell, console):
                segments.append(Segment(s.text, pre + s.style + post if s.style
                                        else pre + post))
            segments.append(Segment(" " * (cell_width - cell.cell_len) + pad, pre + post))
        table_width = sum(self._widths) + 2 * CELL_PADDING * len(self._widths)
        segments.append(Segment(" " * max(0, width - table_width),
                                row_style + over + _meta(row, 0, out_of_bounds=True)))
        return Strip(segments).adjust_cell_length(max(width, table_width), base).simplify()
