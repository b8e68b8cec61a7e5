"""The line at the top of an episode: score (coloured by band), verdict, error counts,
the decision in force.

The verdict reads as :mod:`dqaf_tui.widgets.verdict_style` words it: a take that
cannot be judged shows no score and no counts, only "CANNOT BE JUDGED: REDO"; a
passing take with major items "PASS, N things to fix" (the badge gives the major
count). A take with no assessment shows its state, or, when it failed, FAILED and the
beginning of the reason (the feedback panel has it in full). What matters most comes
first: a narrow terminal cuts the end of the line (the duration, the reason), not the
decision.
"""

from __future__ import annotations

from rich.text import Text
from textual.widget import Widget

from dqaf_tui.episode import EpisodeState
from dqaf_tui.report import Assessment
from dqaf_tui.widgets.score_style import score_style
from dqaf_tui.widgets.verdict_style import failure_text, verdict_label

DECISION_STYLES = {"accept": "bold green", "redo": "bold magenta"}


def _decision(text: Text, decision: str | None, decided_by: str | None) -> None:
    if decision:
        who = f" by {decided_by}" if decided_by else ""
        text.append(f"{decision.upper()}{who}", style=DECISION_STYLES.get(decision, "bold"))
    else:
        text.append("undecided", style="dim")


def header_text(key: str, a: Assessment | None, state: str, decision: str | None,
                decided_by: str | None, reason: str | None = None, path: str = "") -> Text:
    """The header of episode ``key``: ``a`` its assessment (None: none yet, ``state``
    says why, and ``reason`` why it failed, ``path`` its folder)."""
    text = Text(no_wrap=True, overflow="ellipsis", end="")
    text.append(f" {key} ", style="bold reverse")
    if a is None:
        if state == EpisodeState.FAILED:
            text.append("  ")
            text.append(" FAILED ", style="bold white on red")
            text.append("  ")
            _decision(text, decision, decided_by)
            text.append(f"  {failure_text(reason, path)}", style="red")
        else:
            text.append(f"  {state}: no assessment yet", style="italic")
        return text
    label = verdict_label(a.verdict, a.errors.major, a.verdict_basis)
    assert label is not None  # an assessment always has a verdict
    text.append("  ")
    if label.judged:
        q = a.quality.score
        text.append("q ")
        text.append(f"{q:.1f}", style=f"bold {score_style(q)}")
        text.append("/10  ")
    text.append(f" {label.long} ", style=label.badge)
    if label.judged:
        text.append("  ")
        if a.verdict != "pass" or not a.errors.major:  # else the badge gives the count
            text.append("major ")
            text.append(str(a.errors.major), style="bold red" if a.errors.major else "")
            text.append(" ")
        text.append("minor ")
        text.append(str(a.errors.minor), style="bold yellow" if a.errors.minor else "")
    text.append("  ")
    _decision(text, decision, decided_by)
    text.append(f"  {a.episode.duration_s:.1f} s", style="dim")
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
             decision: str | None = None, decided_by: str | None = None,
             reason: str | None = None, path: str = "") -> None:
        self._text = header_text(key, a, state, decision, decided_by, reason, path)
        self.refresh()

    def render(self) -> Text:
        return self._text
