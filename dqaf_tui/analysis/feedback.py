"""Template feedback: what went wrong, where, and what to change, from the evidence alone.

The deterministic writer, also the fallback for invalid model-written items. Contract:

- A recording that cannot be judged (``unusable_recording``) gets one item only: what
  is wrong with it, and "redo"; nothing else measured in it means anything.
- Order (``method.md``): the task-completion gap (``incomplete``) first, then the other
  semantic anomalies (backtracking, progress drops, stalls), then threshold violations
  (``exceed``; major before minor), then near-threshold risks (``near``: per metric its
  closest one, metrics closest first). Ties by time. Every major item comes before
  every minor one (a minor regression read from the kinematic trace alone follows the
  major violations): a take that passes with major items lists those first, and the
  item limit never drops a major item for a minor one.
- At most ``max_items`` (5) items. Every item cites the ids of its evidence, its window
  is the evidence window clipped to ``[0, duration]``, its subtask the evidence's
  (``None`` when the plan is empty or the subtask lies outside it), its severity the
  evidence's (``minor`` for near risks).
- Wording (``feedback_wording``): ``what`` gives the window, the step and the value
  against its threshold; ``change`` is advice for the metric and the kind of step; then
  the coaching sentence with most of the metric's keywords, words or phrases (then the
  step's words; each sentence quoted once; none when no sentence has a keyword).
- Idle ends (status ``info``: ``idle_lead_in``, ``idle_lead_out``) are no problem and
  give no item, except a lead-out of ``LONG_LEAD_OUT_S`` (3 s) or more: one minor
  coaching line after the rest ("stop the recording when the arm is back at rest"),
  never a redo.
- Positive summary: when nothing is over a threshold (:func:`within_limits`: idle ends
  and near-threshold risks only), the first item has ``evidence == []``, severity
  ``minor``, subtask ``None`` and the whole episode as its window; it names the trim
  when there is one and says how many metrics came close to their limit. The near
  risks (worded as a margin: "smooth enough, but only just") and a long lead-out's line
  may follow. It is the only item allowed to cite nothing (``feedback_validation``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from dqaf_tui.analysis.feedback_wording import (
    WRITERS,
    Ctx,
    action_of,
    generic_text,
    object_of,
    regression_text,
    step_text,
)
from dqaf_tui.analysis.metrics import texts_of
from dqaf_tui.report import Assessment, Evidence, FeedbackItem, FeedbackWhere
from dqaf_tui.task import Task

MAX_ITEMS = 5
LONG_LEAD_OUT_S = 3.0
def tier(e: Evidence) -> int:
    """Priority tier: 0 an unusable recording or an incomplete plan, 1 other semantic
    anomalies, 2 major exceedances, 3 minor exceedances, 4 near-threshold risks, 5 idle
    ends (``info``)."""
    if e.metric == "unusable_recording":
        return 0
    if e.status == "info":
        return 5
    if e.status == "near":
        return 4
    if e.kind == "semantic":
        return 0 if e.metric == "incomplete" else 1
    return 2 if e.severity == "major" else 3


def _closeness(e: Evidence) -> float:
    if e.value is None or e.threshold is None:
        return 0.0
    return -abs(e.threshold - e.value) / max(abs(e.threshold), 1e-9)


def within_limits(evidence: Sequence[Evidence]) -> bool:
    """Nothing over a threshold: every evidence item an idle end (``info``) or a
    near-threshold risk (``near``). Such a take gets the positive summary first."""
    return all(e.status in ("info", "near") for e in evidence)


class TemplateFeedback:
    """The deterministic feedback writer (module docstring)."""

    name = "template"

    def __init__(self, max_items: int = MAX_ITEMS) -> None:
        self.max_items = max_items

    def write(self, assessment: Assessment, task: Task) -> list[FeedbackItem]:
        used: set[str] = set()  # coaching sentences already quoted
        unusable = [e for e in assessment.evidence if e.metric == "unusable_recording"]
        if unusable:  # nothing else said of such a take means anything
            return [self.item(unusable, assessment, task, used)]
        groups = self.groups(assessment.evidence)
        coaching = [[e] for e in assessment.evidence if e.metric == "idle_lead_out"
                    and (e.value or 0.0) >= LONG_LEAD_OUT_S]
        near_ids = {e.id for e in assessment.evidence if e.status == "near"}
        if not within_limits(assessment.evidence):
            return [self.item(g, assessment, task, used)
                    for g in (groups + coaching)[:self.max_items]]
        items = [self.item(g, assessment, task, used)
                 for g in (groups + coaching)[:self.max_items - 1]]
        listed = sum(1 for it in items if set(it.evidence) & near_ids)
        return [self.summary(assessment, task, listed), *items]

    @staticmethod
    def groups(evidence: Sequence[Evidence]) -> list[list[Evidence]]:
        """Evidence grouped into items, in priority order (module docstring)."""
        firm = sorted((e for e in evidence if tier(e) < 4),
                      key=lambda e: (e.severity != "major", tier(e), e.t_start, e.metric))
        near: dict[str, Evidence] = {}
        for e in sorted((e for e in evidence if tier(e) == 4),
                        key=lambda e: (-_closeness(e), e.t_start)):
            near.setdefault(e.metric, e)
        return [[e] for e in firm] + [[e] for e in near.values()]

    def item(self, group: list[Evidence], a: Assessment, task: Task,
             used: set[str] | None = None) -> FeedbackItem:
        """The item for a group of evidence (the first one sets metric and step)."""
        e = group[0]
        plan = list(a.plan or task.plan)
        dur = max(a.episode.duration_s, 0.0)
        t0 = max(0.0, min(x.t_start for x in group))
        t1 = min(dur, max(x.t_end for x in group)) if dur > 0 else max(x.t_end for x in group)
        sub = e.subtask if e.subtask is not None and 1 <= e.subtask <= len(plan) else None
        step = step_text(plan[sub - 1]) if sub is not None else ""
        ctx = Ctx(e=e, plan=plan, step=step, kind=action_of(step), near=e.status == "near",
                   obj=object_of(step, *plan, task.description),
                   when=f"Between {t0:.1f} s and {max(t0, t1):.1f} s",
                   during=f", during \"{step}\"," if step else ",",
                   cut=a.episode.status == "aborted")
        if e.metric in ("backtracking", "progress_drop"):
            what, change = regression_text(ctx, _went_to(e, a, plan))
        else:
            what, change = WRITERS.get(e.metric, generic_text)(ctx)
        if ctx.near:
            change = "To keep a margin: " + change[:1].lower() + change[1:]
        tip = "" if ctx.cut and e.metric == "incomplete" else coaching_tip(  # no coaching
            task.coaching, e.metric, step, set() if used is None else used)  # for a cut file
        return FeedbackItem(
            what=what, change=f"{change} {tip}".strip(),
            where=FeedbackWhere(subtask=sub, t_start=round(t0, 3), t_end=round(max(t0, t1), 3)),
            evidence=[x.id for x in group], source="template",
            severity="major" if any(x.severity == "major" and x.status == "exceed"
                                    for x in group) else "minor")

    @staticmethod
    def summary(a: Assessment, task: Task, close: int = 0) -> FeedbackItem:
        """The positive summary (nothing over a threshold: idle ends and ``close``
        near-threshold risks at most)."""
        done = " and the plan was completed" if a.plan_completed else ""
        what = (f"No problems found: every metric stayed within its threshold{done} "
                f"({a.episode.duration_s:.1f} s, quality {a.quality.score:.1f} of 10).")
        if close == 1:
            what += " One came close to its limit: a margin to keep, below."
        elif close:
            what += f" {close} came close to their limits: margins to keep, below."
        trim = a.trim
        if trim is not None and (trim.cut_start_s > 0 or trim.cut_end_s > 0):
            what += (f" For training, {trim.cut_start_s:.1f} s of idle lead-in and "
                     f"{trim.cut_end_s:.1f} s of lead-out can be trimmed.")
        change = "Nothing to change: keep this pace and technique."
        if task.coaching.strip():
            change += " " + _sentences(task.coaching)[0]
        end = round(max(a.episode.duration_s, 0.0), 3)
        whole = FeedbackWhere(subtask=None, t_start=0.0, t_end=end)
        return FeedbackItem(what=what, change=change, evidence=[], severity="minor", where=whole)


def _went_to(e: Evidence, a: Assessment, plan: list[str]) -> str:
    """The plan step a regression went back to (lowest subtask in its window)."""
    rows = [u.subtask for u in a.semantic_trace if e.t_start - 1e-6 <= u.t <= e.t_end + 1e-6]
    m = re.search(r"to step (\d+)", e.detail)
    low = min(rows) if rows else (int(m.group(1)) if m else None)
    if low is None or not 1 <= low <= len(plan) or (e.subtask is not None and low >= e.subtask):
        return ""
    return step_text(plan[low - 1])


def _sentences(text: str) -> list[str]:
    return [s.strip() for s in re.split(r"(?<=[.!?])\s+", text.strip()) if s.strip()]


def coaching_tip(coaching: str, metric: str, step: str, used: set[str]) -> str:
    """The unused coaching sentence with most of the metric's keywords (a keyword is a
    word or a phrase of whole words: ``MetricTexts``; a phrase, being more specific,
    counts its words), ties broken by words of the step ("" when none has a keyword);
    marks it used."""
    keys = texts_of(metric).keywords
    steps = {w for w in re.findall(r"[a-z]+", step.lower()) if len(w) > 3}
    best, score = "", (0, 0)
    for s in _sentences(coaching):
        words = re.findall(r"[a-z]+", s.lower().replace("n't", " not"))  # don't: do not
        text = f" {' '.join(words)} "
        n = (sum(k.count(" ") + 1 for k in keys if f" {k} " in text),
             len(steps & set(words)))
        if s not in used and n[0] > 0 and n > score:
            best, score = s, n
    if best:
        used.add(best)
    return best
