"""Graceful degradation: a model stage that fails is replaced, per call, by the embedded one.

- :class:`FallbackSemantic`: each update tries the primary (VLM) backend; a failed
  update (server down, model missing, timeout, invalid answers, a crash) is replaced by
  the fallback (kinematic) update at the same time. While the server's circuit breaker
  is open (``guard.Breaker``: ``max_failures`` failed model calls in a row, or a call
  unanswered at its episode's deadline; it carries over between episodes), or once the
  episode's deadline has passed, updates use the fallback immediately. The deadline
  clock starts at :meth:`FallbackSemantic.begin` (``trace()`` calls it) or at the first
  update of an episode whose status is not ``recording``: updates made while the
  episode is still being recorded are bounded by the client's timeouts only, so a long
  recording never uses up the deadline, and the deadline bounds the work after the
  episode. Without a fallback, a failed update is left out of the trace (``update()``
  raises).
- :class:`FallbackFeedback`: the template writer replaces a failed LLM writer, and is
  used at once while the breaker is open or when the episode's deadline has passed.
  The feedback shares the semantic stage's deadline (``guard.Deadlines``: one deadline
  across both stages of an episode) and closes it.
- :class:`FallbackLog`: what fell back, where and why, per episode id, as provenance
  notes (:meth:`FallbackLog.notes`).

Nothing here hangs: every primary call is bounded by the client's timeouts and the
deadline (``client.deadline_scope``), and the fallbacks contact no server.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from dqaf_tui.analysis.backends import FeedbackWriter, SemanticBackend
from dqaf_tui.episode import Episode, EpisodeState
from dqaf_tui.llm.client import LlmError, deadline_scope
from dqaf_tui.llm.guard import Breaker, Deadlines
from dqaf_tui.llm.pool import run_bounded
from dqaf_tui.report import Assessment, FeedbackItem, SemanticUpdate
from dqaf_tui.task import Task

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FallbackEvent:
    """One replaced call: stage (``semantic``/``feedback``), episode id, update time (s),
    failure kind (``LlmError.kind``, ``deadline``, ``disabled`` or an exception name)."""

    stage: str
    episode: str
    kind: str
    detail: str
    t: float | None = None


class FallbackLog:
    """Thread-safe record of fallbacks, shared by the stages of one session."""

    def __init__(self) -> None:
        self._events: list[FallbackEvent] = []
        self._lock = threading.Lock()

    def add(self, event: FallbackEvent) -> None:
        with self._lock:
            self._events.append(event)

    def events(self, episode: str | None = None, stage: str | None = None
               ) -> list[FallbackEvent]:
        with self._lock:
            return [e for e in self._events if (episode is None or e.episode == episode)
                    and (stage is None or e.stage == stage)]

    def clear(self, episode: str) -> None:
        with self._lock:
            self._events = [e for e in self._events if e.episode != episode]

    def notes(self, episode: str) -> list[str]:
        """Provenance notes: per stage and failure kind, how many calls and which times."""
        out = []
        groups: dict[tuple[str, str], list[FallbackEvent]] = {}
        for e in self.events(episode):
            groups.setdefault((e.stage, e.kind), []).append(e)
        for (stage, kind), evs in groups.items():
            detail = evs[-1].detail[:160]
            if stage == "semantic":
                ts = ", ".join(f"{e.t:g}" for e in sorted(evs, key=lambda e: e.t or 0.0)[:12])
                more = " ..." if len(evs) > 12 else ""
                out.append(f"semantic: {len(evs)} VLM update(s) replaced by the fallback "
                           f"at t = {ts}{more} s ({kind}: {detail})")
            else:
                out.append(f"{stage}: the model writer failed ({kind}: {detail}); "
                           "template feedback used")
        return out


#: A failure this close to its deadline (s) was cut by it.
_AT_DEADLINE_S = 0.1


@dataclass
class _EpisodeState:
    updates: int = 0
    replaced: int = 0
    logged: set[str] = field(default_factory=set)  # failure kinds already in the log


def _kind(exc: BaseException) -> str:
    return str(getattr(exc, "kind", "") or type(exc).__name__)


def _detail(exc: BaseException) -> str:
    """The failure in words without its kind (notes put ``kind: detail`` together)."""
    if isinstance(exc, LlmError):
        return str(exc.args[0]) if exc.args else exc.kind
    return str(exc)


def _at_deadline(kind: str, deadline: float | None) -> bool:
    """A timeout at (or after) the episode's deadline: the call was cut by it."""
    return kind == "timeout" and deadline is not None \
        and time.monotonic() >= deadline - _AT_DEADLINE_S


def _log_failure(what: str, exc: Exception) -> None:
    """Log a model call the fallback replaces, with its traceback: a warning when the
    model failed (:class:`LlmError`: server down, timeout, unusable answer), an error
    for anything else (a bug on our side)."""
    level = logging.WARNING if isinstance(exc, LlmError) else logging.ERROR
    logger.log(level, "%s failed (%s): the fallback is used", what, _kind(exc), exc_info=exc)


class FallbackSemantic:
    """A semantic backend that never fails for a model's sake (module docstring).

    ``breaker`` (default: one of its own with ``max_failures``) and ``deadlines``
    (default: its own, ``deadline_s``) are shared with the feedback wrapper of the same
    stages by :func:`with_fallback`'s callers (``llm.selection``)."""

    def __init__(self, primary: SemanticBackend, fallback: SemanticBackend | None, *,
                 deadline_s: float = 240.0, max_failures: int = 3,
                 concurrency: int | None = None, log: FallbackLog | None = None,
                 breaker: Breaker | None = None, deadlines: Deadlines | None = None) -> None:
        self.primary = primary
        self.fallback = fallback
        self.name = primary.name
        self.deadline_s = deadline_s
        self.max_failures = max_failures
        self.concurrency = concurrency or int(getattr(primary, "concurrency", 2))
        self.log = log or FallbackLog()
        self.breaker = breaker or Breaker(max_failures)
        self.deadlines = deadlines or Deadlines(deadline_s)
        self._states: OrderedDict[str, _EpisodeState] = OrderedDict()
        self._lock = threading.Lock()

    def begin(self, episode: Episode, deadline_s: float | None = None) -> None:
        """Start the episode's deadline clock now (shared with the feedback stage)."""
        with self._lock:
            self._new(episode.id)
        self.deadlines.begin(episode.id, deadline_s)

    def _new(self, key: str) -> _EpisodeState:
        st = self._states[key] = _EpisodeState()
        self._states.move_to_end(key)
        while len(self._states) > 64:
            self._states.popitem(last=False)
        return st

    def _skip(self, episode: Episode) -> tuple[_EpisodeState, float | None, str, str]:
        """The episode's state, its deadline, and why the primary is skipped
        (``deadline`` or ``disabled``, with the words; '' when it is not)."""
        with self._lock:
            st = self._states.get(episode.id) or self._new(episode.id)
            st.updates += 1
        deadline = self.deadlines.get(episode.id)
        if deadline is None and episode.status is not EpisodeState.RECORDING:
            deadline = self.deadlines.begin(episode.id)
        if deadline is not None and time.monotonic() >= deadline:
            return st, deadline, "deadline", "episode deadline passed"
        why = self.breaker.blocked()  # last: after the cool-down, '' makes this the probe
        return st, deadline, ("disabled" if why else ""), why

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        """The primary's update at ``t``, or the fallback's when it fails or is skipped."""
        st, deadline, skip, why = self._skip(episode)
        if skip:
            return self._replace(episode, task, t, st, skip, why)
        try:
            with deadline_scope(deadline):
                out = self.primary.update(episode, task, t)
        except Exception as e:  # any failure of the model stage falls back
            kind = _kind(e)
            with self._lock:
                first = kind not in st.logged  # logged once per kind and episode:
                st.logged.add(kind)            # the provenance notes count them all
            opened = self.breaker.failed(kind, at_deadline=_at_deadline(kind, deadline))
            if first:
                _log_failure(f"semantic update of {episode.id} at t = {t:g} s", e)
            if opened:
                logger.warning("%s: %s", episode.id, self.breaker.status())
            return self._replace(episode, task, t, st, kind, _detail(e))
        self.breaker.succeeded()
        return out

    def _replace(self, episode: Episode, task: Task, t: float, st: _EpisodeState,
                 kind: str, detail: str) -> SemanticUpdate:
        self.log.add(FallbackEvent("semantic", episode.id, kind, detail, round(float(t), 6)))
        with self._lock:
            st.replaced += 1
        if self.fallback is None:
            raise _NoFallback(kind, detail)
        return self.fallback.update(episode, task, t).model_copy(update={"source": "kinematic"})

    def trace(self, episode: Episode, task: Task, times: Sequence[float]) -> list[SemanticUpdate]:
        """Updates at ``times`` (bounded concurrency), the deadline clock started now and
        the episode's earlier fallback events cleared (a new trace replaces them).
        Without a fallback, failed updates are left out."""
        self.begin(episode)
        self.log.clear(episode.id)

        def one(t: float) -> SemanticUpdate | None:
            try:
                return self.update(episode, task, t)
            except _NoFallback:
                return None

        return [u for u in run_bounded(one, list(times), self.concurrency) if u is not None]

    def name_for(self, episode: Episode | str) -> str:
        """Provenance name: the primary's, the fallback's when every update fell back,
        ``<primary>+<fallback>`` when some did."""
        key = episode if isinstance(episode, str) else episode.id
        st = self._states.get(key)
        fb = self.fallback.name if self.fallback is not None else "none"
        if st is None or st.replaced == 0:
            return self.name
        return fb if st.replaced >= st.updates else f"{self.name}+{fb}"


class _NoFallback(Exception):
    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind = kind


class FallbackFeedback:
    """A feedback writer that falls back to the template writer (module docstring)."""

    def __init__(self, primary: FeedbackWriter, fallback: FeedbackWriter, *,
                 log: FallbackLog | None = None, breaker: Breaker | None = None,
                 deadlines: Deadlines | None = None, deadline_s: float = 240.0,
                 max_failures: int = 3) -> None:
        self.primary = primary
        self.fallback = fallback
        self.name = primary.name
        self.log = log or FallbackLog()
        self.breaker = breaker or Breaker(max_failures)
        self.deadlines = deadlines or Deadlines(deadline_s)
        self._fell_back: set[str] = set()
        self._lock = threading.Lock()

    def write(self, assessment: Assessment, task: Task) -> list[FeedbackItem]:
        """The primary's items, or the template's when it fails, the breaker is open or
        the episode's deadline (started by the semantic stage, else now) has passed."""
        key = assessment.episode.id
        deadline = self.deadlines.active(key)
        try:
            if time.monotonic() >= deadline:
                return self._replace(assessment, task, "deadline",
                                     "episode deadline passed before the feedback")
            why = self.breaker.blocked()
            if why:
                return self._replace(assessment, task, "disabled", why)
            try:
                with deadline_scope(deadline):
                    items = self.primary.write(assessment, task)
            except Exception as e:  # any failure of the model stage falls back
                kind = _kind(e)
                self.breaker.failed(kind, at_deadline=_at_deadline(kind, deadline))
                _log_failure(f"feedback of {key}", e)
                return self._replace(assessment, task, kind, _detail(e))
            self.breaker.succeeded()
            with self._lock:
                self._fell_back.discard(key)
            return items
        finally:
            self.deadlines.end(key, deadline)

    def _replace(self, assessment: Assessment, task: Task, kind: str, detail: str
                 ) -> list[FeedbackItem]:
        key = assessment.episode.id
        self.log.add(FallbackEvent("feedback", key, kind, detail))
        with self._lock:
            self._fell_back.add(key)
        return self.fallback.write(assessment, task)

    def name_for(self, episode: str) -> str:
        """Provenance name: the fallback's when this episode's feedback fell back."""
        with self._lock:
            return self.fallback.name if episode in self._fell_back else self.name


def with_fallback(primary: Any, fallback: Any, **kwargs: Any) -> Any:
    """Wrap a stage: a feedback writer (has ``write``) in :class:`FallbackFeedback`, a
    semantic backend in :class:`FallbackSemantic` (``kwargs``: ``deadline_s``,
    ``max_failures``, ``concurrency`` (semantic only), ``log``, ``breaker``,
    ``deadlines``)."""
    if hasattr(primary, "write"):
        kwargs.pop("concurrency", None)
        return FallbackFeedback(primary, fallback, **kwargs)
    return FallbackSemantic(primary, fallback, **kwargs)
