"""The feedback: what went wrong, where (subtask and time window), and what to change.

Each item is a short block, major items first and otherwise in the writer's priority
order, with the evidence ids it cites so the operator can find them in the evidence
table. An item whose evidence only came close to
its thresholds is marked ``near`` (a margin to keep), not ``minor``: the header's minor
count counts the items over their threshold; the positive summary is marked ``ok``. A
provisional assessment (the models' final one is pending) says so first. A take that
could not be assessed shows the error instead, and that it can be marked for redo.
"""

from __future__ import annotations

from rich.console import Group
from rich.text import Text

from dqaf_tui.report import Assessment, FeedbackItem
from dqaf_tui.widgets.wrapped_text import WrappedText

_MARK = {"major": ("MAJOR", "bold white on red"), "minor": ("minor", "black on yellow"),
         "near": ("near", "black on grey70"), "ok": ("ok", "black on green")}


def _where(item: FeedbackItem, plan: list[str]) -> str:
    where = f"{item.where.t_start:.1f}–{item.where.t_end:.1f} s"
    k = item.where.subtask
    if k is not None:
        name = plan[k - 1] if 0 < k <= len(plan) else ""
        where = f"subtask {k}" + (f" “{name}”" if name else "") + f", {where}"
    return where


def feedback_block(item: FeedbackItem, plan: list[str],
                   near: frozenset[str] = frozenset()) -> Text:
    """One item; ``near``: the ids of the evidence that only came close to a threshold
    (an item citing only those is marked ``near``). The positive summary, the one item
    that cites nothing (``feedback_validation``), is marked ``ok``."""
    close = item.severity == "minor" and bool(item.evidence) and set(item.evidence) <= near
    label, style = _MARK["ok" if not item.evidence else "near" if close else item.severity]
    text = Text()
    text.append(f" {label} ", style=style)
    text.append(" ")
    text.append(item.what, style="bold")
    text.append("\n  where  ", style="dim")
    text.append(_where(item, plan))
    if item.evidence:
        text.append("  [" + ", ".join(item.evidence) + "]", style="dim")
    text.append("\n  change ", style="dim")
    text.append(item.change, style="bold green")
    return text


def failure_block(reason: str) -> Text:
    """What an operator reads for a take that could not be assessed: the error, and
    that it can be marked for redo."""
    text = Text()
    text.append(" FAILED ", style=_MARK["major"][1])
    text.append(" ")
    text.append("This take could not be assessed: ", style="bold")
    text.append(reason, style="bold red")
    text.append("\n  change ", style="dim")
    text.append("Redo the take, and mark this one for redo. A recording that is fixed "
                "on disk is assessed again.", style="bold green")
    return text


def provisional_block(note: str) -> Text:
    """The line above a provisional assessment's feedback: what is still pending."""
    text = Text()
    text.append(" provisional ", style="bold black on grey70")
    text.append(" ")
    text.append(note.split(":", 1)[-1].strip(), style="italic")
    return text


class FeedbackPanel(WrappedText):
    """The feedback items of one assessment (see module docstring)."""

    def show(self, assessment: Assessment | None, failure: str | None = None,
             provisional: str | None = None) -> None:
        """The items of ``assessment``; without one, why the take could not be
        assessed (``failure``, in full) and what to do, or that none is there yet.
        ``provisional``: the assessment is provisional, this note says what is pending
        (shown above the items)."""
        if assessment is None:
            self.update(Text("no assessment yet", style="dim italic") if failure is None
                        else failure_block(failure))
            return
        # major first, each part in the writer's order (its priority: an anomaly such
        # as a backtrack before a threshold violation), not by time
        items = sorted(assessment.feedback, key=lambda f: f.severity != "major")
        head = [provisional_block(provisional)] if provisional else []
        if not items:
            self.update(Group(*head, Text("No feedback: nothing to change in this episode.",
                                          style="green")))
            return
        near = frozenset(e.id for e in assessment.evidence if e.status == "near")
        self.update(Group(*head, *(feedback_block(f, assessment.plan, near) for f in items)))
