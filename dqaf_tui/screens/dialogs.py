"""Small modal dialogs: the operator's name at start-up, the reason for a redo."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label


class OperatorPrompt(ModalScreen[str]):
    """Asks who is operating (recorded with every decision); dismisses with the name."""

    def compose(self) -> ComposeResult:
        with Vertical(classes="dialog"):
            yield Label("Who is operating? (recorded with every decision)")
            yield Input(placeholder="operator name", id="operator")
            yield Label("enter to start", classes="hint")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        name = event.value.strip()
        if name:
            self.dismiss(name)
        else:
            self.notify("an operator name is needed", severity="warning")


class RedoReasonPrompt(ModalScreen[str | None]):
    """Asks why an episode is to be redone. Dismisses with the reason ("" = none given)
    or None when cancelled with escape."""

    BINDINGS: ClassVar = [Binding("escape", "cancel", "Cancel")]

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
