"""Completion judged at the end of an episode: the trace, refined by the final pose.

A causal progress estimate is read row by row, and at the very end an operator who
has finished and brought the arm back to rest often aligns with an earlier moment of
the reference (the rest pose before the grasp looks like the rest pose after the
release), so the last update reads "step 3 of 5" for a finished take. The final
assessment knows more than any causal update: the episode is over. Rule, with ``P``
the highest progress the trace reached, first at update ``k``:

- the last update already completes the plan (``score.plan_completed``): unchanged;
- else, when the final pose matches a reference's final pose (``EndState.matches``,
  from ``progress.KinematicProgress.end_state``) **and** ``P >= REACHED`` (90, the
  completion level of ``score.plan_completed``: the trace did complete the plan, and
  only its reading of the way back to rest regressed), the take is complete: every update
  after ``k`` that lies below ``P`` takes ``k``'s reading (the arm coming back to rest
  is not a regression) and the last update reads the plan's last step at 100 %, its
  rationale saying why;
- otherwise unchanged. The final pose alone cannot tell completion: a take cut at half
  while carrying the object close to the table ends 0.3-0.6 from the references' final
  pose, as clean takes do (0-0.8), and a causal trace may read 80 % there; with
  ``REACHED = 80`` two of seven such cuts passed in one split of the real episodes.
"""

from __future__ import annotations

from collections.abc import Sequence

from dqaf_tui.analysis.backends import EndState, progress_of
from dqaf_tui.analysis.score import plan_completed
from dqaf_tui.report import SemanticUpdate

REACHED = 90.0


def settle(trace: Sequence[SemanticUpdate], plan_len: int, end: EndState | None
           ) -> tuple[list[SemanticUpdate], str | None]:
    """The trace refined by the end state (module docstring), and a note when changed."""
    rows = list(trace)
    if not rows or end is None or plan_completed(rows, plan_len) or not end.matches:
        return rows, None
    k = max(range(len(rows)), key=lambda i: (rows[i].progress, -i))
    peak = rows[k]
    if peak.progress < REACHED:
        return rows, None
    held = {"progress": peak.progress, "subtask": peak.subtask,
            "completion": peak.completion}
    for i in range(k + 1, len(rows)):
        if rows[i].progress < peak.progress:
            rows[i] = rows[i].model_copy(update=held)
    last = max(plan_len, 1)
    why = (f"the final pose matches the references' final pose (distance "
           f"{end.distance:.2f} <= {end.tolerance:.2f}) after progress reached "
           f"{peak.progress:.0f}: the task is done")
    rows[-1] = rows[-1].model_copy(update={
        "progress": progress_of(last, 100.0, last), "subtask": last, "completion": 100.0,
        "rationale": f"{rows[-1].rationale}; {why}".lstrip("; ")})
    return rows, why
