"""The two swappable stages of an assessment, as small interfaces.

- A **semantic-progress backend** turns an episode and its task into semantic updates
  ``(subtask, completion, rationale, anomaly)`` at given times. The kinematic backend
  (reference alignment, no model) and the VLM backend (Ollama) implement it.
- A **feedback writer** turns the trace, the evidence, the score and the task's
  coaching text into feedback items. The template writer and the LLM writer
  implement it.

Backends are chosen once at start-up (``select_backends``-style code in the CLI or
the watcher) and named in the report's provenance (``name``). Updates are
independent of each other, so a backend takes them one at a time (``update``) and the
caller may run several concurrently or while the episode is still being recorded.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from dqaf_tui.episode import Episode
from dqaf_tui.report import Assessment, FeedbackItem, SemanticUpdate
from dqaf_tui.task import Task


def progress_of(subtask: int, completion: float, plan_len: int) -> float:
    """The paper's global progress ``p = 100 / L * ((i - 1) + c / 100)``, clipped to [0, 100]."""
    if plan_len <= 0:
        return max(0.0, min(100.0, completion))
    p = 100.0 / plan_len * ((subtask - 1) + completion / 100.0)
    return max(0.0, min(100.0, p))


def update_times(duration: float, every: float) -> list[float]:
    """Update instants ``every, 2 every, ...`` up to the end, the end itself included.

    The last update is at ``duration`` so that the final state of the episode is always
    judged (a 12.1 s episode with 2.5 s updates: 2.5, 5, 7.5, 10, 12.1).
    """
    if duration <= 0:
        return []
    times = []
    k = 1
    while k * every < duration - 1e-9:
        times.append(round(k * every, 6))
        k += 1
    times.append(round(duration, 6))
    return times


@dataclass
class BackendStatus:
    """What a backend can do right now, in words for the status bar and the report."""

    name: str
    ok: bool = True
    detail: str = ""
    notes: list[str] = field(default_factory=list)


class SemanticBackend(Protocol):
    """Semantic progress at update times. ``name`` goes into provenance
    (``kinematic`` or ``vlm:<model>``)."""

    name: str

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        """The semantic update at time ``t`` using only frames up to ``t``."""
        ...

    def trace(self, episode: Episode, task: Task, times: Sequence[float]) -> list[SemanticUpdate]:
        """Updates at every time in ``times`` (a backend may batch or parallelize)."""
        ...


class FeedbackWriter(Protocol):
    """Feedback items from an assessment whose trace, evidence and score are filled in.

    Every item must cite existing evidence ids, lie inside the episode and name a
    subtask of the plan (``analysis.feedback_validation`` checks it)."""

    name: str

    def write(self, assessment: Assessment, task: Task) -> list[FeedbackItem]:
        ...
