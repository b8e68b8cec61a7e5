"""The live panel: the episode being recorded, its progress trace growing, its alerts.

Fed from the engine's coalesced live updates (``LiveUpdate.trace`` is the progress so
far as ``[(t, progress)]``) and its alerts, newest last.
"""

from __future__ import annotations

from collections.abc import Sequence

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical

from dqaf_tui.analysis.metrics import texts_of
from dqaf_tui.events import Alert, LiveUpdate
from dqaf_tui.widgets.progress_trace import ProgressTrace
from dqaf_tui.widgets.text_block import TextBlock

SHOWN_ALERTS = 3


def live_title(update: LiveUpdate, plan_len: int) -> Text:
    text = Text()
    text.append(" ● REC ", style="bold white on dark_red")
    text.append(f" {update.episode}  {update.duration_s:.1f} s  {update.frames} frames",
                style="bold")
    if update.progress is not None:
        text.append(f"  {update.progress:.0f} %", style="bold cyan")
    if update.subtask is not None:
        of = f"/{plan_len}" if plan_len else ""
        text.append(f"  subtask {update.subtask}{of}")
        if update.subtask_name:
            text.append(f" {update.subtask_name}", style="italic")
    return text


def alerts_text(alerts: Sequence[Alert]) -> Text:
    if not alerts:
        return Text("no alerts", style="dim")
    lines = []
    for a in alerts[-SHOWN_ALERTS:]:
        line = Text("⚠ ", style="bold yellow")
        line.append(f"{a.t_start:.1f}–{a.t_end:.1f}s ", style="dim")
        line.append(f"{texts_of(a.metric).short}: ", style="bold")
        line.append(a.message)
        lines.append(line)
    return Text("\n").join(lines)


class LivePanel(Vertical):
    """The recording in progress (see module docstring)."""

    DEFAULT_CSS = """
    LivePanel { height: auto; }
    LivePanel > ProgressTrace { height: 5; }
    """

    def compose(self) -> ComposeResult:
        yield TextBlock(id="live-title")
        yield ProgressTrace(id="live-trace")
        yield TextBlock(id="live-alerts")

    def show(self, update: LiveUpdate, alerts: Sequence[Alert], plan: Sequence[str] = ()
             ) -> None:
        self.query_one("#live-title", TextBlock).update(live_title(update, len(plan)))
        self.query_one(ProgressTrace).show(update.trace, update.duration_s, plan,
                                           empty="waiting for the first progress update")
        self.query_one("#live-alerts", TextBlock).update(alerts_text(alerts))
