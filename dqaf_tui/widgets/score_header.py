"""The line at the top of an episode: score (coloured by band), verdict, error counts."""

from __future__ import annotations

from rich.text import Text
from textual.widget import Widget

from dqaf_tui.report import Assessment
from dqaf_tui.widgets.score_style import score_style

DECISION_STYLES = {"accept": "bold green", "redo": "bold magenta"}


def header_text(key: str, a: Assessment | None, state: str, decision: str | None,
                decided_by: str | None) -> Text:
    text = Text()
    text.append(f" {key} ", style="bold reverse")
    if a is None:
        text.append(f"  {state}: no assessment yet", style="italic")
        return text
    q = a.quality.score
    text.append("  q ")
    text.append(f"{q:.1f}", style=f"bold {score_style(q)}")
    text.append("/10  ")
    text.append(" PASS " if a.verdict == "pass" else " FAIL ",
                style="bold black on green" if a.verdict == "pass" else "bold white on red")
    text.append("  major ")
    text.append(str(a.errors.major), style="bold red" if a.errors.major else "")
    text.append(" minor ")
    text.append(str(a.errors.minor), style="bold yellow" if a.errors.minor else "")
    text.append(f"  {a.episode.duration_s:.1f} s", style="dim")
    text.append("  ")
    if decision:
        who = f" by {decided_by}" if decided_by else ""
        text.append(f"{decision.upper()}{who}", style=DECISION_STYLES.get(decision, "bold"))
    else:
        text.append("undecided", style="dim")
    return text


class ScoreHeader(Widget):
    """Score, verdict, error counts and the decision in force for one episode.

    One line of fixed height: a change repaints it without a new layout."""

    DEFAULT_CSS = """
    ScoreHeader { height: 1; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self._text = Text()

    def show(self, key: str, a: Assessment | None, state: str = "",
             decision: str | None = None, decided_by: str | None = None) -> None:
        self._text = header_text(key, a, state, decision, decided_by)
        self.refresh()

    def render(self) -> Text:
        return self._text
