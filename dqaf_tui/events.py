"""The engine's event stream: small typed messages the TUI (or ``watch --headless``) consumes.

Every event names the episode it is about by its key (its path relative to the
recordings root, POSIX style) and carries the wall-clock ``time`` it was raised.
``to_json()`` gives the headless form: one object per event with at least
``event``, ``episode`` and ``time`` (``interfaces.md``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

from dqaf_tui.episode import EpisodeState


@dataclass(frozen=True)
class Event:
    """Base of every engine event."""

    kind: ClassVar[str] = "event"
    episode: str | None
    time: float = field(default_factory=time.time, kw_only=True)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        return {"event": self.kind, "episode": d.pop("episode"), "time": d.pop("time"), **d}


@dataclass(frozen=True)
class Discovered(Event):
    kind: ClassVar[str] = "discovered"
    path: str
    task: str | None = None
    state: EpisodeState = EpisodeState.DISCOVERED


@dataclass(frozen=True)
class StateChanged(Event):
    """A new state of the episode (never ``discovered``: that is :class:`Discovered`)."""

    kind: ClassVar[str] = "state"
    state: EpisodeState
    reason: str | None = None


@dataclass(frozen=True)
class LiveUpdate(Event):
    """Progress of an episode being recorded (or analyzed)."""

    kind: ClassVar[str] = "live"
    frames: int
    duration_s: float
    progress: float | None = None
    subtask: int | None = None
    subtask_name: str | None = None
    segments: int = 0
    trace: list[tuple[float, float]] = field(default_factory=list)


@dataclass(frozen=True)
class Alert(Event):
    """A major event seen live: stall, chatter burst, arm at its limits, regression."""

    kind: ClassVar[str] = "alert"
    metric: str
    message: str
    t_start: float = 0.0
    t_end: float = 0.0


@dataclass(frozen=True)
class Assessed(Event):
    """An assessment is stored; ``summary`` has score, verdict, error counts and
    ``provisional``.

    ``provisional``: the take just ended and this is its provisional assessment
    (complete, with kinematic progress standing in for the VLM updates still pending
    and template feedback: ``watch.provisional``); the final one follows in a second
    ``Assessed`` event with ``provisional`` False and a new ``assessment_id``, which
    replaces it. ``latency_s``: seconds from the recording's last write to this event."""

    kind: ClassVar[str] = "assessed"
    assessment_id: int
    summary: dict[str, Any] = field(default_factory=dict)
    latency_s: float | None = None
    provisional: bool = False


@dataclass(frozen=True)
class EngineError(Event):
    kind: ClassVar[str] = "error"
    message: str


@dataclass(frozen=True)
class Notice(Event):
    """Something to tell the operator that is neither an error nor about one episode
    (``episode`` is None): e.g. that the start-up scan found nothing to watch, and why."""

    kind: ClassVar[str] = "notice"
    message: str
    severity: str = "information"
    """``information`` or ``warning`` (there is something here the operator may have
    meant to watch)."""


@dataclass(frozen=True)
class BackendsChanged(Event):
    """Which backends are in use, in words for a status bar (episode is None)."""

    kind: ClassVar[str] = "backends"
    semantic: str
    feedback: str
    detail: str = ""
