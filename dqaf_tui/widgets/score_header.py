"""The line at the top of an episode: score (coloured by band), verdict, error counts,
the decision in force.

The verdict reads as :mod:`dqaf_tui.verdict_style` words it: a take that
cannot be judged shows no score and no counts, only "CANNOT BE JUDGED: REDO"; a
passing take with major items "PASS, N things to fix" (the badge gives the major
count). A provisional assessment (the take just ended, the models' final one is pending) is
marked so. A take with no assessment shows its state, or, when it failed, FAILED and the
beginning of the reason (the feedback panel has it in full). What matters most comes
first, and on a narrow terminal the line gets shorter (:func:`fitted_header`: no
duration, the key's last part, short counts) before anything is cut: the decision
stays in view at 80 columns.
"""

from __future__ import annotations

from rich.text import Text
from textual.widget import Widget

from dqaf_tui.episode import EpisodeState
from dqaf_tui.report import Assessment
from dqaf_tui.verdict_style import failure_text, verdict_label
from dqaf_tui.widgets.score_style import score_style

DECISION_STYLES = {"accept": "bold green", "redo": "bold magenta"}


def _decision(text: Text, decision: str | None, decided_by: str | None,
              short: bool = False) -> None:
    if decision:
        who = f" by {decided_by}" if decided_by and not short else ""
        text.append(f"{decision.upper()}{who}", style=DECISION_STYLES.get(decision, "bold"))
    else:
        text.append("undecided", style="dim")


def _short_key(key: str) -> str:
    """The last part of an episode key, ``…/`` for the parts left out."""
    head, sep, last = key.rpartition("/")
    return f"…/{last}" if sep and head else key


LEVELS = 4
"""How many ever shorter forms :func:`header_text` knows (0: the full line)."""


def header_text(key: str, a: Assessment | None, state: str, decision: str | None,
                decided_by: str | None, reason: str | None = None, path: str = "",
                level: int = 0, provisional: bool = False) -> Text:
    """The header of episode ``key``: ``a`` its assessment (None: none yet, ``state``
    says why, and ``reason`` why it failed, ``path`` its folder; ``provisional``: ``a``
    is the provisional assessment, the models' final one is pending). ``level`` 1 drops
    the duration, 2 also shortens the key to its last part, 3 also shortens the counts
    (``M2 m1``), the score (no ``/10``), the decision (no operator) and the provisional
    mark (``prov.``)."""
    text = Text(no_wrap=True, overflow="ellipsis", end="")
    text.append(f" {_short_key(key) if level >= 2 else key} ", style="bold reverse")
    short = level >= 3
    if a is None:
        if state == EpisodeState.FAILED:
            text.append("  ")
            text.append(" FAILED ", style="bold white on red")
            text.append("  ")
            _decision(text, decision, decided_by, short)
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
        text.append(" " if short else "/10  ")
    text.append(f" {label.long} ", style=label.badge)
    if provisional:
        text.append(" ")
        text.append(" prov. " if short else " provisional ", style="bold black on grey70")
    if a.episode.status == "aborted":  # the recorder stopped writing: not the operator
        text.append(" ")
        text.append(" cut " if short else " recording cut off ", style="bold black on yellow")
    if label.judged:
        text.append("  ")
        if a.verdict != "pass" or not a.errors.major:  # else the badge gives the count
            text.append("M" if short else "major ")
            text.append(str(a.errors.major), style="bold red" if a.errors.major else "")
            text.append(" ")
        text.append("m" if short else "minor ")
        text.append(str(a.errors.minor), style="bold yellow" if a.errors.minor else "")
    text.append("  ")
    _decision(text, decision, decided_by, short)
    if level == 0:
        text.append(f"  {a.episode.duration_s:.1f} s", style="dim")
    return text


def fitted_header(width: int, key: str, a: Assessment | None, state: str,
                  decision: str | None, decided_by: str | None, reason: str | None = None,
                  path: str = "", provisional: bool = False) -> Text:
    """The longest form of :func:`header_text` that fits ``width`` cells (the shortest
    when none does; a failure's reason is then cut at the end): the decision stays in
    view on an 80-column terminal."""
    text = Text()
    for level in range(LEVELS):
        text = header_text(key, a, state, decision, decided_by, reason, path, level,
                           provisional)
        if text.cell_len <= width:
            break
    return text


class ScoreHeader(Widget):
    """Score, verdict, error counts and the decision in force for one episode.

    One line of fixed height: a change repaints it without a new layout."""

    DEFAULT_CSS = """
    ScoreHeader { height: 1; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self._shown: tuple[str, Assessment | None, str, str | None, str | None, str | None,
                           str, bool] = ("", None, "", None, None, None, "", False)
        self._text: tuple[int, Text] | None = None

    def show(self, key: str, a: Assessment | None, state: str = "",
             decision: str | None = None, decided_by: str | None = None,
             reason: str | None = None, path: str = "", provisional: bool = False) -> None:
        self._shown = (key, a, state, decision, decided_by, reason, path, provisional)
        self._text = None
        self.refresh()

    def render(self) -> Text:
        """The header fitted to the widget's width (built once per change and width)."""
        width = self.size.width
        if self._text is None or self._text[0] != width:
            self._text = (width, fitted_header(width, *self._shown))
        return self._text[1]
