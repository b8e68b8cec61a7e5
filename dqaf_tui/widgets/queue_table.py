"""The queue: every episode of the watched tree, one row each.

Rows come from the queue model in display order; :meth:`QueueTable.show` rebuilds the
table and keeps the cursor on the same episode (or on the top row when it was there,
so with newest-first order the cursor follows the latest episode). Live progress only
rewrites the state cell of its row (:meth:`QueueTable.show_live`).

The state cell of a take assessed provisionally (the models' final assessment is
pending or queued, ``watch.provisional``) reads "◌ provisional" until the final one
arrives.
The verdict cell words the verdict as :mod:`~dqaf_tui.verdict_style` does
(``cannot judge: redo`` without a score, ``pass, 2 to fix``); for a take that failed or
stopped without an assessment it shows the beginning of the reason.

Under :data:`NARROW` columns (an 80-column terminal) the table is narrowed so that the
decision stays in view: the task column goes (the episode key names its folder, the
status bar the task), so do the major/minor counts (the verdict says "pass, 2 to
fix"), the episode cell keeps its last 22 characters and the live state drops its bar.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

from rich.text import Text
from textual.binding import Binding
from textual.widgets import DataTable

from dqaf_tui.episode import EpisodeState
from dqaf_tui.events import LiveUpdate
from dqaf_tui.verdict_style import clip, failure_text, verdict_label
from dqaf_tui.watch.provisional import is_provisional
from dqaf_tui.watch.queue_model import QueueRow
from dqaf_tui.widgets.score_style import score_style

COLUMNS = (("episode", "episode"), ("task", "task"), ("state", "state"), ("dur", "dur"),
           ("score", "score"), ("verdict", "verdict"), ("M/m", "errors"), ("decision", "decision"))
_STATE_STYLES = {EpisodeState.RECORDING: "bold red", EpisodeState.ANALYZING: "cyan",
                 EpisodeState.ASSESSED: "green", EpisodeState.ABORTED: "yellow",
                 EpisodeState.FAILED: "bold red", EpisodeState.COMPLETE: "",
                 EpisodeState.DISCOVERED: "dim"}
_DECISIONS = {"accept": ("✓ accept", "bold green"), "redo": ("↻ redo", "bold magenta")}
REASON_CELLS = 18
NARROW = 100
"""Below this many columns the table drops and shortens cells (module docstring)."""
NARROW_DROPPED = ("task", "errors")


def _cut(text: str, n: int) -> str:
    """The end of ``text`` (an episode key or task: their last part tells them apart)."""
    return text if len(text) <= n else "…" + text[-(n - 1):]


def progress_bar(fraction: float, cells: int = 5) -> str:
    full = round(max(0.0, min(1.0, fraction)) * cells)
    return "▰" * full + "▱" * (cells - full)


def state_cell(row: QueueRow, live: LiveUpdate | None, narrow: bool = False) -> Text:
    if row.state == EpisodeState.RECORDING or (
            live is not None and row.state == EpisodeState.DISCOVERED):
        if live is not None and live.progress is not None and narrow:
            return Text(f"● rec {live.progress:3.0f}%", style="bold red")
        if live is not None and live.progress is not None:
            return Text(f"● rec {progress_bar(live.progress / 100)} {live.progress:3.0f}%",
                        style="bold red")
        seconds = f" {live.duration_s:.0f}s" if live is not None else ""
        return Text(f"● rec{seconds}", style="bold red")
    if row.state in (EpisodeState.ANALYZING, EpisodeState.ASSESSED) \
            and row.report is not None and is_provisional(row.report):
        return Text("◌ provisional", style="cyan")
    if row.state == EpisodeState.ANALYZING:
        return Text("◌ analyzing", style="cyan")
    if row.state == EpisodeState.FAILED:
        return Text("✗ failed", style="bold red")
    if row.state == EpisodeState.ASSESSED and row.report is not None \
            and (row.report.get("episode") or {}).get("status") == "aborted":
        return Text("✂ cut off", style="bold yellow")  # the recorder stopped writing
    return Text(row.state, style=_STATE_STYLES.get(row.state, ""))


def key_cells(width: int) -> int:
    """How much of an episode's key the queue shows on a terminal ``width`` cells wide:
    what the other columns leave (about 88 cells of the wide table), at least 24; 22 on
    the narrow table."""
    return 22 if width < NARROW else max(24, width - 88)


def row_cells(row: QueueRow, live: LiveUpdate | None, error: str | None,
              narrow: bool = False, key_width: int = 24) -> list[Text | str]:
    """The cells of ``row`` in :data:`COLUMNS` order (without the narrow table's
    dropped columns when ``narrow``), its key cut to ``key_width`` cells."""
    duration = live.duration_s if live is not None else row.duration_s
    dur = "" if duration is None else f"{duration:.1f}s"
    score: Text | str = ""
    if row.score is not None:
        score = Text(f"{row.score:.1f}", style=f"bold {score_style(row.score)}")
    ended_badly = row.state in (EpisodeState.FAILED, EpisodeState.ABORTED)
    problem = error or (row.reason if ended_badly else None)
    outcome = verdict_label(row.verdict, row.major, (row.report or {}).get("verdict_basis"))
    errors = "" if row.major is None else f"{row.major}/{row.minor or 0}"
    if problem and not row.assessed:
        verdict: Text | str = Text(clip(failure_text(problem, row.path), REASON_CELLS),
                                   style="red")
    elif outcome is not None:
        verdict = Text(outcome.short, style=outcome.style)
        if not outcome.judged:  # a score and counts of a take that cannot be judged mislead
            score, errors = "", ""
    else:
        verdict = ""
    label, style = _DECISIONS.get(row.decision or "", ("", ""))
    if narrow:
        return [_cut(row.key, key_width), state_cell(row, live, True), dur, score, verdict,
                Text(label, style=style)]
    return [_cut(row.key, key_width), _cut(row.task or "", 12), state_cell(row, live), dur,
            score, verdict, errors, Text(label, style=style)]


class QueueTable(DataTable[Text | str], inherit_bindings=False):
    """The episodes of the queue (see module docstring).

    The table moves its cursor but leaves ``enter`` to the screen's remappable
    ``open`` binding (a mouse click still selects a row)."""

    BINDINGS: ClassVar = [
        Binding("up", "cursor_up", "Cursor up", show=False),
        Binding("down", "cursor_down", "Cursor down", show=False),
        Binding("pageup", "page_up", "Page up", show=False),
        Binding("pagedown", "page_down", "Page down", show=False),
        Binding("home", "scroll_top", "Top", show=False),
        Binding("end", "scroll_bottom", "Bottom", show=False),
    ]

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id, cursor_type="row", zebra_stripes=True)
        self.narrow = False
        self.key_width = 24
        self._add_columns()

    def _add_columns(self) -> None:
        for label, key in COLUMNS:
            if not (self.narrow and key in NARROW_DROPPED):
                self.add_column(label, key=key)

    def set_width(self, width: int) -> bool:
        """Lay the table out for a terminal ``width`` cells wide: the narrow columns
        (module docstring) or the full ones, the keys as long as they fit
        (:func:`key_cells`); True when that changed (the caller then shows the rows
        again)."""
        narrow, keys = width < NARROW, key_cells(width)
        if (narrow, keys) == (self.narrow, self.key_width):
            return False
        self.key_width = keys
        if narrow != self.narrow:
            self.narrow = narrow
            self.clear(columns=True)
            self._add_columns()
        return True

    @property
    def current_key(self) -> str | None:
        """The episode under the cursor."""
        if self.row_count == 0:
            return None
        try:
            key = self.coordinate_to_cell_key(self.cursor_coordinate).row_key.value
        except Exception:  # the cursor is past the rows during a rebuild
            return None
        return key

    def show(self, rows: Sequence[QueueRow], live: Mapping[str, LiveUpdate],
             errors: Mapping[str, str]) -> None:
        """Rebuild from ``rows`` (display order), keeping the cursor's episode."""
        keep = None if self.cursor_row == 0 else self.current_key
        self.clear()
        for row in rows:
            self.add_row(*row_cells(row, live.get(row.key), errors.get(row.key), self.narrow,
                                    self.key_width), key=row.key)
        keys = [r.key for r in rows]
        self.move_cursor(row=keys.index(keep) if keep in keys else 0, animate=False)

    def show_live(self, row: QueueRow, live: LiveUpdate) -> None:
        """Rewrite the state and duration cells of ``row`` from a live update."""
        if row.key not in self.rows:
            return
        self.update_cell(row.key, "state", state_cell(row, live, self.narrow),
                         update_width=True)
        self.update_cell(row.key, "dur", f"{live.duration_s:.1f}s", update_width=True)
