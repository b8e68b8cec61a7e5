"""Small modal dialogs: the operator's name, the reason for a redo.

Both leave with escape, and the app's quit keys (``q``/``ctrl+q``, remappable) quit
from them: a modal screen hides the app's own bindings, so each dialog binds quit
itself; a key its text box takes (``q``) is typed, the others (``ctrl+q``) quit.
"""

from __future__ import annotations

from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label

from dqaf_tui import keymap as k

START_HINT = "enter to give it · escape to go on without a name"
DECISION_HINT = "enter to record the decision · escape to cancel it"


class OperatorPrompt(ModalScreen[str | None]):
    """Asks who is operating (recorded with every decision); dismisses with the name,
    or None when left with escape (the app then runs without an operator and asks
    again at the first decision: ``hint`` says which of the two this is)."""

    BINDINGS: ClassVar = [Binding("escape", "cancel", "Cancel"),
                          k.binding(k.QUIT, "app.quit", "Quit", show=False)]

    def __init__(self, hint: str = START_HINT) -> None:
        super().__init__()
        self.hint = hint

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label("Who is operating? (recorded with every decision)")
            yield Input(placeholder="operator name", id="operator")
            yield Label(self.hint, classes="hint")

    def suggest(self, name: str) -> None:
        """Offer ``name`` (who decided last at this station) unless something has been
        typed already: it stands in the box, selected, so enter takes it and typing
        replaces it."""
        box = self.query_one("#operator", Input)
        if box.value:
            return
        box.value = name
        box.select_all()
        self.query_one(".hint", Label).update(  # a name is text, never markup
            Text(f"enter: {name} again · type to change it · escape: no name"))

    def on_input_submitted(self, event: Input.Submitted) -> None:
        name = event.value.strip()
        if name:
            self.dismiss(name)
        else:
            self.notify("an operator name is needed (escape: none for now)",
                        severity="warning")

    def action_cancel(self) -> None:
        self.dismiss(None)


class RedoReasonPrompt(ModalScreen[str | None]):
    """Asks why an episode is to be redone. Dismisses with the reason ("" = none given)
    or None when cancelled with escape."""

    BINDINGS: ClassVar = [Binding("escape", "cancel", "Cancel"),
                          k.binding(k.QUIT, "app.quit", "Quit", show=False)]

    def __init__(self, key: str) -> None:
        super().__init__()
        self.episode_key = key

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label(f"Redo {self.episode_key}: why? (optional)")
            yield Input(placeholder="e.g. dropped the can", id="reason")
            yield Label("enter to mark for redo (kept on disk) · escape to cancel",
                        classes="hint")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value.strip())

    def action_cancel(self) -> None:
        self.dismiss(None)
