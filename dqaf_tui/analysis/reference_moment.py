"""Which moment of the expert's demonstration matches a moment of the operator's take.

The kinematic progress backend aligns the take to the references and words each
update's match: "right arm pose matches the reference at 8.7 s of 11.3 s: Lift the can"
(``analysis/progress.py``; ``tau`` is on the time axis of the task's first reference,
``[reference].episode``, onto which the other references are mapped). That moment is
read back from the update's rationale. An update without it (a VLM trace) falls back
to the task's captioned reference frame of the update's subtask
(``[reference].frames``), the moment an expert described for that step.

The reference episode is the task file's (``provenance.task_source`` ``file:<path>``,
read again here: the report does not copy the task). Pure apart from reading that
TOML file; no Textual.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from dqaf_tui.errors import DqafError
from dqaf_tui.report import Assessment, SemanticUpdate
from dqaf_tui.task import Task, load_task

_MATCH = re.compile(r"matches the reference at (\d+(?:\.\d+)?) s of")


@dataclass(frozen=True)
class ReferenceMoment:
    """``t`` seconds into the reference episode ``episode`` (a path, or
    ``<dataset>#<id>``), and how that moment was found, in words."""

    episode: Path
    t: float
    how: str


def matched_time(update: SemanticUpdate) -> float | None:
    """The reference time the alignment matched ``update`` to (None if not worded)."""
    m = _MATCH.search(update.rationale)
    return float(m.group(1)) if m else None


def task_of(a: Assessment) -> Task | None:
    """The task file the assessment was made with, when it came from one that still
    loads."""
    source = a.provenance.task_source
    if not source.startswith("file:"):
        return None
    try:
        return load_task(source.removeprefix("file:"))
    except DqafError:
        return None


def reference_moment(a: Assessment, update: SemanticUpdate | None,
                     task: Task | None = None) -> ReferenceMoment | str:
    """The reference moment matching ``update`` (module docstring), or why there is
    none, in words. ``task``: the assessment's task when already loaded."""
    if update is None:
        return "no progress update to match"
    task = task if task is not None else task_of(a)
    if task is None or task.reference is None or not task.reference.all_episodes:
        return "the task names no reference demonstration"
    episode = task.reference.all_episodes[0]
    tau = matched_time(update)
    if tau is not None:
        return ReferenceMoment(episode, tau, "matched")
    frames = [f for f in task.reference.frames if f.subtask == update.subtask]
    if frames:
        return ReferenceMoment(episode, frames[0].t, f"captioned, subtask {update.subtask}")
    return f"no reference moment for subtask {update.subtask}"
