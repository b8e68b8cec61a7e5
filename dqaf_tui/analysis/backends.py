"""The two swappable stages of an assessment, as small interfaces.

- A **semantic-progress backend** turns an episode and its task into semantic updates
  ``(subtask, completion, rationale, anomaly)`` at given times. The kinematic backend
  (reference alignment, no model) and the VLM backend (Ollama) implement it.
- A **feedback writer** turns the trace, the evidence, the score and the task's
  coaching text into feedback items. The template writer and the LLM writer
  implement it.

Backends are chosen once per task (``session.Session.backends_for``, and
``llm.selection`` when models are enabled) and named in the report's provenance
(``name``). Updates are independent of each other, so a backend takes them one at a
time (``update``) and the caller may run several concurrently or while the episode is
still being recorded.

What some backends can do besides, each a small runtime-checkable protocol that the
pipeline asks with ``isinstance`` (never ``getattr`` on a hoped-for name):

- :class:`BatchTracing`: trace several episodes in one pass (the kinematic backend);
- :class:`EndStates`: how the episode's final pose compares with the references'
  (the kinematic backend; completion at the end, ``completion.py``);
- :class:`Attributed`: which backend actually served an episode and what happened on
  the way (the model fallback wrappers, ``llm.fallback``);
- :class:`Wrapping`: a backend around another (the watcher's cache of live updates),
  so that the protocols above are looked for in the one inside as well.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, TypeGuard, runtime_checkable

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


@dataclass(frozen=True)
class EndState:
    """How far the episode's final pose lies from the nearest reference's (RMS
    z-distance) and the distance within which it matches."""

    distance: float
    tolerance: float

    @property
    def matches(self) -> bool:
        return self.distance <= self.tolerance


class SemanticBackend(Protocol):
    """Semantic progress at update times. ``name`` goes into provenance
    (``kinematic`` or ``vlm:<model>``)."""

    @property
    def name(self) -> str:
        """Read-only: an attribute or a property (a wrapper's is its inner one's)."""
        ...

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


@runtime_checkable
class BatchTracing(Protocol):
    """A backend that traces several episodes of one task in one pass."""

    def trace_many(self, episodes: Sequence[Episode], task: Task,
                   times: Sequence[Sequence[float]]) -> list[list[SemanticUpdate]]:
        """:meth:`SemanticBackend.trace` of each episode: the same updates."""
        ...


@runtime_checkable
class EndStates(Protocol):
    """A backend that can compare an episode's final pose with the references'."""

    def end_state(self, episode: Episode) -> EndState | None:
        """None when it cannot tell (an empty episode, other joints)."""
        ...


class NotesLog(Protocol):
    """What happened to the backends for one episode (fallbacks, time-outs)."""

    def notes(self, key: str) -> list[str]:
        ...


@runtime_checkable
class Attributed(Protocol):
    """A backend that knows which backend actually served each episode."""

    @property
    def log(self) -> NotesLog | None:
        ...

    def name_for(self, key: object) -> str:
        """The name of what served ``key`` (an episode, or its id)."""
        ...


def is_attributed(backend: object) -> TypeGuard[Attributed]:
    """``isinstance(backend, Attributed)``: the same member test, without the runtime
    protocol machinery of ``typing`` (14 us a call in Python 3.11; the pipeline asks
    four times an episode)."""
    return hasattr(backend, "log") and hasattr(backend, "name_for")


def log_of(backend: object) -> NotesLog | None:
    """``backend``'s notes log, when it keeps one (:class:`Attributed`)."""
    return backend.log if is_attributed(backend) else None


def served_by(backend: object, key: object, default: str) -> str:
    """What actually served ``key`` (an episode, or its id): an :class:`Attributed`
    backend (a fallback wrapper) knows; any other is ``default``."""
    return str(backend.name_for(key)) if is_attributed(backend) else default


@runtime_checkable
class Wrapping(Protocol):
    """A backend around another one."""

    @property
    def inner(self) -> SemanticBackend:
        ...
