"""Help: the keys of the screen the operator was on, as bound now (after remapping),
how to move between and within its parts (Textual's own keys, not remappable), and how
to read a take's verdict and the marks of its feedback."""

from __future__ import annotations

from collections.abc import Sequence
from typing import ClassVar

from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen, Screen
from textual.widgets import Label, Static

from dqaf_tui.keymap import DEFAULT_KEYS

NAVIGATION = ("tab / shift+tab: the next / previous part of the screen (the feedback, "
              "the evidence, the queue); ↑ ↓, PageUp / PageDown, Home / End: move or "
              "scroll inside it; the mouse wheel scrolls the part under the pointer")
"""How to move around a screen whose parts scroll on their own."""

VERDICTS = ("PASS: nothing major. PASS, N things to fix: a pass with major items, up to "
            "the task's limit (3 by default): keep the take, fix them next time. FAIL: "
            "more major items than that, or the plan not completed. CANNOT BE JUDGED: "
            "REDO: too short or nothing measurable. In the feedback, MAJOR and minor are "
            "over a limit, near came close to one (a margin to keep), ok is the summary.")
"""How to read a take's outcome and the marks of its feedback."""


def key_rows(screen: Screen[object]) -> list[tuple[str, str, bool]]:
    """(keys, description, enabled) of the station's bindings active on ``screen`` (those
    with an id of :data:`~dqaf_tui.keymap.DEFAULT_KEYS`), several keys of one action
    joined."""
    by_action: dict[tuple[str, str], tuple[list[str], bool]] = {}
    for key, active in screen.active_bindings.items():
        b = active.binding
        if b.id not in DEFAULT_KEYS:
            continue
        display = screen.app.get_key_display(Binding(key, b.action))
        keys, _ = by_action.setdefault((b.action, b.description), ([], active.enabled))
        if display not in keys:
            keys.append(display)
    return [(" / ".join(keys), desc, enabled)
            for (_, desc), (keys, enabled) in by_action.items()]


class HelpScreen(ModalScreen[None]):
    """Lists ``rows`` (from :func:`key_rows`); any of escape, q, F1 or ? closes it."""

    BINDINGS: ClassVar = [Binding("escape,q,f1,question_mark", "dismiss", "Close")]

    def __init__(self, title: str, rows: Sequence[tuple[str, str, bool]]) -> None:
        super().__init__()
        self.title_text = title
        self.rows = list(rows)

    def compose(self) -> ComposeResult:
        table = Table(box=None, show_header=False, padding=(0, 2))
        table.add_column(style="bold cyan", no_wrap=True)
        table.add_column()
        for keys, description, enabled in self.rows:
            table.add_row(keys, Text(description) if enabled
                          else Text(f"{description} (not now)", style="dim"))
        with VerticalScroll(classes="dialog help"):
            yield Label(f"Keys: {self.title_text}", classes="title")
            yield Static(table, id="help-keys")
            yield Static(NAVIGATION, id="help-navigation", classes="hint")
            yield Static(VERDICTS, id="help-verdicts", classes="hint")
            yield Label("escape to close", classes="hint")
