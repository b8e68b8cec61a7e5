"""The operator progress screen: how the station's operator is doing, episode by episode.

For one operator and task at a time (the station's operator first, on the task of their
latest episode; next/previous or the arrow keys show the other operators and tasks in
the store): the summary of their assessed, non-expert episodes (episodes, success
rate, mean ± SEM), a Braille chart of each score and its 5-episode rolling average,
the recurring major issues of their last ten episodes with the newest advice for
each, and a table of the last fifteen episodes with rolling averages. The numbers come
from the study analytics (:mod:`dqaf_tui.analytics.operator_progress`); the store is
read off the UI thread, again whenever a row changes while the screen is open.
"""

from __future__ import annotations

import asyncio
import logging
from typing import ClassVar, Protocol, cast

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import Screen
from textual.widgets import Static

from dqaf_tui import keymap as k
from dqaf_tui.analytics.curves import WINDOW
from dqaf_tui.analytics.operator_progress import ISSUE_WINDOW, OperatorProgress, read_views
from dqaf_tui.screens.messages import RowsChanged
from dqaf_tui.sources.detect import natural_key
from dqaf_tui.watch.engine_api import StationEngine
from dqaf_tui.widgets.key_footer import KeyFooter
from dqaf_tui.widgets.operator_chart import OperatorChart
from dqaf_tui.widgets.operator_panels import (
    TABLE_ROWS,
    empty_text,
    episodes_text,
    issues_text,
    summary_text,
    title_text,
)
from dqaf_tui.widgets.status_bar import StatusBar
from dqaf_tui.widgets.text_block import TextBlock

SECTIONS = ("#operator-summary", "#operator-chart", "#operator-issues", "#operator-episodes")

logger = logging.getLogger(__name__)


class ProgressSource(Protocol):
    """What the screen reads of the app: its operator and its engine's store."""

    operator: str | None
    engine: StationEngine | None


def _step_binding(binding_id: str, arrow: str, action: str, description: str) -> Binding:
    """The binding ``binding_id`` with its default keys plus ``arrow`` (remapping the
    id replaces both); a priority binding, so the arrows reach the screen before the
    scrolling body takes them."""
    return Binding(f"{k.DEFAULT_KEYS[binding_id]},{arrow}", action, description,
                   id=binding_id, priority=True)


class OperatorScreen(Screen[None]):
    """An operator's progress (see module docstring)."""

    TITLE = "Operator progress"
    BINDINGS: ClassVar = [
        k.binding(k.BACK, "back", "Back"),
        _step_binding(k.NEXT, "right", "next_view", "Next operator"),
        _step_binding(k.PREVIOUS, "left", "previous_view", "Prev operator"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.views: list[OperatorProgress] = []
        self.index = 0
        self.message: str | None = "loading…"
        self._wanted: tuple[str, str | None] | None = None
        self._loading = self._stale = False

    @property
    def source(self) -> ProgressSource:
        return cast(ProgressSource, self.app)

    @property
    def view(self) -> OperatorProgress | None:
        return self.views[self.index] if self.views else None

    def compose(self) -> ComposeResult:
        yield TextBlock(id="operator-title")
        with VerticalScroll(id="operator-body"):
            yield Static(id="operator-empty")
            yield TextBlock(id="operator-summary", classes="section")
            yield OperatorChart(id="operator-chart", classes="section")
            yield Static(id="operator-issues", classes="section")
            yield TextBlock(id="operator-episodes", classes="section")
        yield StatusBar()
        yield KeyFooter()

    def on_mount(self) -> None:
        self.query_one("#operator-summary").border_title = (
            f"Summary · mean ± SEM of all, rolling average of the last {WINDOW}")
        self.query_one("#operator-chart").border_title = (
            f"Score per episode (dots) · {WINDOW}-episode rolling average (line)")
        self.draw()
        self.load()

    # ---- loading and drawing ----------------------------------------------------

    def load(self) -> None:
        """Read the store again: now, or after the read in progress (never two at once,
        however often rows change)."""
        self._stale = True
        if not self._loading:
            self._loading = True
            self._load_loop()

    @work(group="operator", exit_on_error=False)
    async def _load_loop(self) -> None:
        try:
            while self._stale:
                self._stale = False
                await self._load_once()
        finally:
            self._loading = False

    async def _load_once(self) -> None:
        engine = self.source.engine
        if engine is None:
            self.message = "the store is not open yet"
            self.draw()
            return
        try:
            views, start = await asyncio.to_thread(read_views, engine.store,
                                                   self.source.operator)
        except Exception as exc:  # a store error: say so, never crash the station
            logger.exception("the operator screen cannot read the store")
            self.message = f"cannot read the store: {exc}"
            self.draw()
            return
        if not self.is_attached:
            return
        wanted = [i for i, v in enumerate(views) if (v.operator, v.task) == self._wanted]
        self.views, self.index = views, wanted[0] if wanted else start
        self.message = None
        self.draw()

    def draw(self) -> None:
        """Show the current view (or the loading / error message)."""
        view = self.view
        title = self.query_one("#operator-title", TextBlock)
        empty = self.query_one("#operator-empty", Static)
        if view is None or self.message is not None:
            title.update(" Progress")
            empty.update(self.message or "")
            empty.display = True
            self._sections(False)
            return
        self._wanted = (view.operator, view.task)
        title.update(title_text(view, self.index, len(self.views)))
        empty.display = view.empty
        self._sections(not view.empty)
        self.refresh_bindings()
        if view.empty:
            others = sorted({v.operator for v in self.views} - {view.operator},
                            key=natural_key)
            empty.update(empty_text(view, others))
            return
        n = len(view.lines)
        self.query_one("#operator-summary", TextBlock).update(summary_text(view))
        self.query_one(OperatorChart).show([x.score for x in view.lines],
                                           [x.score_avg for x in view.lines])
        issues = self.query_one("#operator-issues", Static)
        issues.border_title = "Recurring major issues · " + (
            "the only episode" if n == 1 else f"last {min(n, ISSUE_WINDOW)} episodes")
        issues.update(issues_text(view))
        episodes = self.query_one("#operator-episodes", TextBlock)
        episodes.border_title = (f"Last {min(n, TABLE_ROWS)} of {n} episodes · avg = "
                                 f"{WINDOW}-episode rolling average")
        episodes.update(episodes_text(view))

    def _sections(self, shown: bool) -> None:
        for selector in SECTIONS:
            self.query_one(selector).display = shown

    def on_rows_changed(self, message: RowsChanged) -> None:
        self.load()

    # ---- actions ------------------------------------------------------------------

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action in ("next_view", "previous_view"):
            return True if len(self.views) > 1 and self.message is None else None
        return True

    def action_next_view(self) -> None:
        self._step(+1)

    def action_previous_view(self) -> None:
        self._step(-1)

    def _step(self, step: int) -> None:
        if len(self.views) > 1:
            self.index = (self.index + step) % len(self.views)
            self.query_one("#operator-body", VerticalScroll).scroll_home(animate=False)
            self.draw()

    def action_back(self) -> None:
        self.dismiss()
