"""The queue screen: every episode, the live panel while one is recorded, the filter.

Thin: it draws the app's queue model and forwards keys to the station (decisions,
opening an episode); while another full screen covers it, it only notes that the model
changed and redraws when it is shown again. Accept and redo apply to the highlighted
episode and are enabled when it has an assessment or failed (a failed take can be
marked for redo: ``station.decidable``); undo only when it has a decision in force.
"""

from __future__ import annotations

from typing import ClassVar, cast

from textual import events, on
from textual.app import ComposeResult
from textual.screen import ModalScreen, Screen
from textual.widgets import DataTable, Input

from dqaf_tui import keymap as k
from dqaf_tui.screens.messages import LiveChanged, RowsChanged
from dqaf_tui.screens.station import Station, decidable
from dqaf_tui.watch.queue_model import QueueRow
from dqaf_tui.widgets.key_footer import KeyFooter
from dqaf_tui.widgets.live_panel import LivePanel
from dqaf_tui.widgets.queue_table import QueueTable
from dqaf_tui.widgets.status_bar import StatusBar

SORT_WORDS = {"newest": "newest first", "oldest": "oldest first",
              "score": "score, worst first", "state": "state"}
"""The sort orders of the queue model in words, for the table's title."""


class QueueScreen(Screen[None]):
    """Every episode of the watched tree (see module docstring)."""

    TITLE = "Queue"
    BINDINGS: ClassVar = [
        k.binding(k.OPEN, "open", "Open"),
        k.binding(k.ACCEPT, "accept", "Accept"),
        k.binding(k.REDO, "redo", "Redo"),
        k.binding(k.UNDO, "undo", "Undo"),
        k.binding(k.NEXT, "next", "Next", show=False),
        k.binding(k.PREVIOUS, "previous", "Previous", show=False),
        k.binding(k.OPEN_LATEST, "open_latest", "Latest", show=False),
        k.binding(k.FILTER, "filter", "Filter"),
        k.binding(k.SORT, "sort", "Sort"),
        k.binding(k.BACK, "clear_filter", "Clear filter", show=False),
        k.binding(k.OPERATOR_PROGRESS, "operator_progress", "Progress", show=False),
    ]

    def __init__(self) -> None:
        super().__init__()
        self._binding_state: tuple[bool, ...] = ()
        self._stale = False

    @property
    def station(self) -> Station:
        return cast(Station, self.app)

    def compose(self) -> ComposeResult:
        yield QueueTable(id="queue")
        yield LivePanel(id="live")
        yield Input(placeholder="filter: words to match (episode, task, state, verdict, "
                    "decision) · enter to keep · escape to clear", id="filter")
        yield StatusBar()
        yield KeyFooter()

    def on_mount(self) -> None:
        self.table.set_width(self.size.width)
        self.redraw()

    def on_resize(self, event: events.Resize) -> None:
        if self.table.set_width(event.size.width):
            self.redraw()

    @property
    def table(self) -> QueueTable:
        return self.query_one(QueueTable)

    def selected(self) -> QueueRow | None:
        key = self.table.current_key
        return None if key is None else self.station.model.rows.get(key)

    # ---- drawing ----------------------------------------------------------------

    def redraw(self) -> None:
        model = self.station.model
        visible = model.visible()
        self.table.show(visible, model.live, model.errors)
        self.sub_title = f"sorted by {SORT_WORDS.get(model.sort, model.sort)}" + (
            f", filter “{model.filter_text}”" if model.filter_text else "")
        shown = (f"{len(visible)} of {len(model.rows)}" if model.filter_text
                 else str(len(visible)))
        self.table.border_title = f"Queue · {shown} episodes · {self.sub_title} (s: sort)"
        self._draw_live()
        self._bindings_changed()

    def _bindings_changed(self) -> None:
        """Refresh the footer only when what the keys can do changed (it is rebuilt
        on every refresh, and rows change many times a second while recording)."""
        row = self.selected()
        state = (row is not None, decidable(row), row is not None and bool(row.decision))
        if state != self._binding_state:
            self._binding_state = state
            self.refresh_bindings()

    def _draw_live(self) -> None:
        model = self.station.model
        panel = self.query_one(LivePanel)
        key = model.recording()
        panel.display = key is not None
        if key is not None:
            panel.show(model.live[key], model.alerts.get(key, []), self.station.plan)

    def _covered(self) -> bool:
        """Another full screen (an episode, the progress view) hides this one."""
        stack = self.app.screen_stack
        above = stack[stack.index(self) + 1:] if self in stack else []
        return any(not isinstance(screen, ModalScreen) for screen in above)

    def on_rows_changed(self, message: RowsChanged) -> None:
        # Rebuilding the table while an episode covers it would cost the screen on top
        # (a decision there changes rows): redraw once this screen is back instead.
        if self._covered():
            self._stale = True
        else:
            self.redraw()

    def on_screen_resume(self) -> None:
        if self._stale:
            self._stale = False
            self.redraw()

    def on_live_changed(self, message: LiveChanged) -> None:
        if self._covered():
            self._stale = True
            return
        model = self.station.model
        for key in message.keys:
            row, live = model.rows.get(key), model.live.get(key)
            if row is not None and live is not None:
                self.table.show_live(row, live)
        self._draw_live()

    @on(DataTable.RowHighlighted)
    def _highlighted(self) -> None:
        self._bindings_changed()

    @on(DataTable.RowSelected)
    def _selected(self) -> None:
        self.action_open()

    # ---- actions ------------------------------------------------------------------

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action in ("accept", "redo"):
            row = self.selected()
            return True if decidable(row) else None
        if action == "undo":
            row = self.selected()
            return True if row is not None and row.decision else None
        if action == "open":
            return True if self.selected() is not None else None
        return True

    def action_open(self) -> None:
        row = self.selected()
        if row is not None:
            self.station.open_episode(row.key)

    def action_accept(self) -> None:
        self._decide("accept")

    def action_redo(self) -> None:
        self._decide("redo")

    def action_undo(self) -> None:
        self._decide("undo")

    def _decide(self, action: str) -> None:
        row = self.selected()
        if row is not None:
            self.station.decide(row.key, action)

    def action_next(self) -> None:
        self.table.action_cursor_down()

    def action_previous(self) -> None:
        self.table.action_cursor_up()

    def action_open_latest(self) -> None:
        self.station.open_latest()

    def action_operator_progress(self) -> None:
        from dqaf_tui.screens.operator import OperatorScreen

        self.app.push_screen(OperatorScreen())

    def action_sort(self) -> None:
        self.station.model.cycle_sort()
        self.redraw()

    def action_filter(self) -> None:
        box = self.query_one("#filter", Input)
        box.add_class("-shown")
        box.value = self.station.model.filter_text
        box.focus()

    def action_clear_filter(self) -> None:
        self._set_filter("")
        self.query_one("#filter", Input).remove_class("-shown")
        self.table.focus()

    def _set_filter(self, text: str) -> None:
        self.station.model.filter_text = text
        self.redraw()

    @on(Input.Changed, "#filter")
    def _filter_changed(self, event: Input.Changed) -> None:
        self._set_filter(event.value)

    @on(Input.Submitted, "#filter")
    def _filter_kept(self, event: Input.Submitted) -> None:
        if not event.value.strip():
            self.query_one("#filter", Input).remove_class("-shown")
        self.table.focus()
