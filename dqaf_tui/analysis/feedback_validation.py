"""Checks feedback items against the assessment they were written for, and repairs them.

A feedback item is **valid** for an assessment when (``method.md``, "Cross-modal
evidence and feedback"):

- ``what`` and ``change`` are non-empty;
- every cited evidence id exists in ``assessment.evidence``, and the item cites at least
  one, unless it is the positive summary: an item citing nothing is allowed only when
  nothing is over a threshold (``feedback.within_limits``: the evidence holds idle ends,
  status ``info``, and near-threshold risks, ``near``, at most);
- its window is ordered (``t_start <= t_end``), finite and inside ``[0, duration]`` within
  ``tolerance`` seconds, and, when it cites evidence, overlaps the cited evidence windows
  (within ``overlap_slack`` seconds: an item about 30 s citing an event at 10 s is wrong);
- its subtask is ``None`` or in ``1..len(plan)`` (only ``None`` when the plan is empty).

The list is valid when each item is and there are at most ``max_items`` items and no
more items than the evidence supports (:func:`item_limit`: one per evidence item, plus
the summary when nothing is over a threshold).

:func:`repair_feedback` keeps the valid items and replaces each invalid one by the
fallback writer's item for the same evidence (the first unused fallback item citing one
of its valid ids; else the first fallback item whose evidence no kept item covers), and
drops what it cannot replace; redundant items (citing only evidence already covered)
are dropped too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from dqaf_tui.analysis.backends import FeedbackWriter
from dqaf_tui.analysis.feedback import MAX_ITEMS, within_limits
from dqaf_tui.report import Assessment, FeedbackItem
from dqaf_tui.task import Task

TOLERANCE_S = 0.1
OVERLAP_SLACK_S = 1.0



def item_limit(assessment: Assessment, max_items: int) -> int:
    """Most items the evidence supports: one per item, one more for the positive
    summary when nothing is over a threshold (:func:`within_limits`), at least 1, at
    most ``max_items``."""
    ev = assessment.evidence
    summary = 1 if within_limits(ev) else 0
    return min(max_items, max(1, len(ev) + summary if ev else 1))

def item_problems(item: FeedbackItem, assessment: Assessment, index: int = 1,
                  tolerance: float = TOLERANCE_S,
                  overlap_slack: float = OVERLAP_SLACK_S) -> list[str]:
    """Problems of one item, in words (empty when valid); ``index`` names it (1-based)."""
    name = f"item {index}"
    out: list[str] = []
    if not item.what.strip():
        out.append(f"{name} has an empty 'what'")
    if not item.change.strip():
        out.append(f"{name} has an empty 'change'")
    known = assessment.evidence_by_id()
    unknown = [i for i in item.evidence if i not in known]
    out += [f"{name} cites unknown evidence id {i!r}" for i in unknown]
    if not item.evidence and not within_limits(assessment.evidence):
        out.append(f"{name} cites no evidence (only the summary of an episode with "
                   "nothing over a threshold may)")
    w, dur = item.where, assessment.episode.duration_s
    if not (math.isfinite(w.t_start) and math.isfinite(w.t_end)):
        out.append(f"{name} has a non-finite time window")
        return out
    if w.t_start > w.t_end:
        out.append(f"{name} window starts after it ends ({w.t_start:.2f} > {w.t_end:.2f} s)")
    if w.t_start < -tolerance or w.t_end > dur + tolerance:
        out.append(f"{name} window {w.t_start:.2f}-{w.t_end:.2f} s lies outside the episode "
                   f"(0-{dur:.2f} s)")
    cited = [known[i] for i in item.evidence if i in known]
    if cited and not any(w.t_start <= e.t_end + overlap_slack and
                         e.t_start <= w.t_end + overlap_slack for e in cited):
        spans = ", ".join(f"{e.id} {e.t_start:.1f}-{e.t_end:.1f} s" for e in cited)
        out.append(f"{name} window {w.t_start:.1f}-{w.t_end:.1f} s does not overlap its "
                   f"evidence ({spans})")
    n_plan = len(assessment.plan)
    if w.subtask is not None and not 1 <= w.subtask <= n_plan:
        allowed = f"1..{n_plan}" if n_plan else "none: the plan is empty"
        out.append(f"{name} names subtask {w.subtask}, outside the plan ({allowed})")
    return out


def validate_feedback(items: Sequence[FeedbackItem], assessment: Assessment,
                      max_items: int = MAX_ITEMS) -> list[str]:
    """Every problem of the list and of its items, in words; empty when valid."""
    out: list[str] = []
    if not items:
        out.append("no feedback items")
    limit = item_limit(assessment, max_items)
    if len(items) > limit:
        out.append(f"{len(items)} items, at most {limit} allowed "
                   f"({len(assessment.evidence)} evidence items, cap {max_items})")
    for k, it in enumerate(items, start=1):
        out += item_problems(it, assessment, k)
    return out


def _minimal_task(a: Assessment) -> Task:
    return Task(name=a.episode.task or "task", plan=list(a.plan))


def repair_feedback(items: Sequence[FeedbackItem], assessment: Assessment,
                    fallback: FeedbackWriter, task: Task | None = None,
                    max_items: int = MAX_ITEMS) -> list[FeedbackItem]:
    """Valid items kept, invalid ones replaced from ``fallback`` (module docstring).

    ``task`` gives the fallback its coaching text; without it a task with the
    assessment's plan is used. Never returns an empty list.
    """
    spare = list(fallback.write(assessment, task or _minimal_task(assessment)))
    known = assessment.evidence_by_id()
    out: list[FeedbackItem] = []
    covered: set[str] = set()

    def take(it: FeedbackItem) -> None:
        out.append(it)
        covered.update(it.evidence)

    for k, it in enumerate(items, start=1):
        if not item_problems(it, assessment, k):
            if not it.evidence or not set(it.evidence) <= covered:
                take(it)
            continue
        ids = [i for i in it.evidence if i in known]
        pick = next((s for s in spare if set(s.evidence) & set(ids)), None)
        if pick is None:
            pick = next((s for s in spare if not set(s.evidence) & covered), None)
        if pick is not None:
            spare.remove(pick)
            if not pick.evidence or not set(pick.evidence) <= covered:
                take(pick)
    limit = item_limit(assessment, max_items)
    out = out[:limit]
    return out or list(fallback.write(assessment, task or _minimal_task(assessment)))[:limit]
