"""Live assessment of an episode while it is being recorded.

As frames arrive, semantic updates are computed at each update time the recording has
passed (``k * update_seconds``), in a bounded pool so slow model calls never hold the
watcher, and cached; telemetry segments are measured as they complete and live alerts
are raised the moment a major event is seen (a major run of a metric: stall, chatter
burst, arm at its limits, jerk; or a regression of the progress trace).

When the episode ends, :meth:`LiveAssessment.finish` runs the ordinary ``assess`` with
the semantic backend wrapped by :class:`CachedSemantic`: only the updates not yet
computed (the final one) are asked for, and the feedback is written. Backends are
causal (an update at ``t`` uses only samples and frames up to ``t``), so the result
equals the offline assessment of the finished episode.

With model stages, ``finish`` first hands a *provisional* assessment to its caller
(``watch.provisional``: the VLM updates so far, kinematic ones standing in for the
rest, template feedback) the moment the last frame is read, starts the model's
feedback on it, and then computes the final assessment, which reuses that feedback
unless the final update changed the evidence. The kinematic cross-check trace is
computed once for both.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

from dqaf_tui.analysis.anomalies import trace_anomalies
from dqaf_tui.analysis.backends import NotesLog, SemanticBackend, log_of, served_by
from dqaf_tui.analysis.feedback import TemplateFeedback
from dqaf_tui.analysis.metrics import METRICS, texts_of
from dqaf_tui.analysis.pipeline import Backends, Context, assess
from dqaf_tui.analysis.segments import runs, statuses
from dqaf_tui.analysis.telemetry import TelemetryMeasurement, measure
from dqaf_tui.analysis.thresholds import resolve
from dqaf_tui.episode import Episode
from dqaf_tui.events import Alert, Event, LiveUpdate
from dqaf_tui.report import Assessment, SemanticUpdate
from dqaf_tui.task import Task
from dqaf_tui.watch.provisional import (
    ProvisionalSemantic,
    SpeculativeFeedback,
    pending_stages,
    provisional_note,
)


def _tkey(t: float) -> float:
    return round(t, 6)


@dataclass
class CachedSemantic:
    """A semantic backend whose updates computed during recording are reused."""

    inner: SemanticBackend
    cache: dict[float, SemanticUpdate] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.inner.name

    @property
    def log(self) -> NotesLog | None:
        return log_of(self.inner)

    def name_for(self, episode: object) -> str:
        return served_by(self.inner, episode, self.inner.name)

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        hit = self.cache.get(_tkey(t))
        return hit if hit is not None else self.inner.update(episode, task, t)

    def trace(self, episode: Episode, task: Task, times: Sequence[float]) -> list[SemanticUpdate]:
        missing = [t for t in times if _tkey(t) not in self.cache]
        if missing:
            for t, u in zip(missing, self.inner.trace(episode, task, missing), strict=True):
                self.cache[_tkey(t)] = u
        return [self.cache[_tkey(t)] for t in times]


class LiveAssessment:
    """Incremental assessment of one growing episode (see module docstring)."""

    def __init__(self, key: str, task: Task, backends: Backends, context: Context,
                 emit: Callable[[Event], None], pool: ThreadPoolExecutor) -> None:
        self.key, self.task, self.backends, self.context = key, task, backends, context
        self.emit, self.pool = emit, pool
        self.cached = CachedSemantic(backends.semantic) if backends.semantic else None
        self._pending: dict[float, Future[SemanticUpdate]] = {}
        self._alerted: set[tuple[str, int]] = set()
        self._segments_seen = 0
        self._lock = threading.Lock()
        self._thresholds = resolve(task)

    def on_frames(self, episode: Episode) -> None:
        """Advance with the episode read so far (called after each batch of new frames)."""
        every = self.task.analysis.update_seconds
        if self.cached is not None:
            k = len(self._pending) + 1
            while k * every <= episode.duration - 1.0 / episode.fps + 1e-9:
                t = _tkey(k * every)
                if t not in self._pending:
                    self._pending[t] = self.pool.submit(self._compute, episode, t)
                k += 1
        meas = measure(episode, self.task.analysis.segment_seconds,
                       self._thresholds.metric_config())
        done = max(0, len(meas.windows) - 1)  # the last window is still growing
        if done > self._segments_seen:
            self._segments_seen = done
            self._telemetry_alerts(meas, done)
        trace = self.trace_so_far()
        self._semantic_alerts(trace, episode.duration)
        last = trace[-1] if trace else None
        self.emit(LiveUpdate(
            self.key, frames=episode.n_frames, duration_s=round(episode.duration, 3),
            progress=None if last is None else last.progress,
            subtask=None if last is None else last.subtask,
            subtask_name=None if last is None or not self.task.plan
            else self.task.plan[min(last.subtask, len(self.task.plan)) - 1],
            segments=done, trace=[(u.t, u.progress) for u in trace]))

    def _compute(self, episode: Episode, t: float) -> SemanticUpdate:
        assert self.cached is not None
        u = self.cached.inner.update(episode, self.task, t)
        with self._lock:
            self.cached.cache[t] = u
        return u

    def trace_so_far(self) -> list[SemanticUpdate]:
        if self.cached is None:
            return []
        with self._lock:
            return [self.cached.cache[t] for t in sorted(self.cached.cache)]

    def _telemetry_alerts(self, meas: TelemetryMeasurement, done: int) -> None:
        for name in METRICS:
            lv = self._thresholds.get("segment", name)
            vals = meas.segment_values(name)[:done]
            for r in runs(name, vals, statuses(vals, lv.theta), lv.theta, lv.spread):
                if r.severity != "major" or (name, r.segments[0]) in self._alerted:
                    continue
                self._alerted.add((name, r.segments[0]))
                w0, w1 = meas.windows[r.segments[0]], meas.windows[r.segments[-1]]
                self.emit(Alert(self.key, metric=name, message=texts_of(name).alert,
                                t_start=round(w0.t_start, 2), t_end=round(w1.t_end, 2)))

    def _semantic_alerts(self, trace: list[SemanticUpdate], duration: float) -> None:
        if len(trace) < 2:
            return
        for e in trace_anomalies(trace, len(self.task.plan), duration):
            k = (e.metric, int(e.t_start * 10))
            if e.metric == "incomplete" or k in self._alerted:  # judged only at the end
                continue
            self._alerted.add(k)
            self.emit(Alert(self.key, metric=e.metric, message=texts_of(e.metric).alert,
                            t_start=e.t_start, t_end=e.t_end))

    def finish(self, episode: Episode,
               provisional: Callable[[Assessment], None] | None = None) -> Assessment:
        """The final assessment: waits for pending updates, computes the rest.

        With ``provisional`` and model stages that still owe work (a VLM trace, a model
        feedback writer), the provisional assessment is passed to it first (module
        docstring); the model feedback starts on it at once."""
        b = self.backends
        vlm_pending, feedback_pending = pending_stages(b)
        kinematic = CachedSemantic(b.kinematic) if b.kinematic is not None else None
        feedback = b.feedback
        if provisional is not None and (vlm_pending or feedback_pending):
            with self._lock:
                done = dict(self.cached.cache) if self.cached is not None else {}
            semantic: SemanticBackend | None = self.cached
            if vlm_pending and self.cached is not None:
                semantic = ProvisionalSemantic(self.cached.name, done, kinematic)
            note = provisional_note(vlm_pending, feedback_pending)
            guess = assess(episode, self.task, Backends(
                semantic=semantic, feedback=TemplateFeedback(), kinematic=kinematic,
                notes=[*b.notes, note]), self.context)
            if feedback_pending:
                feedback = SpeculativeFeedback(b.feedback, guess, self.task)
            provisional(guess)
        self._wait_pending()
        backends = Backends(semantic=self.cached, feedback=feedback,
                            kinematic=kinematic, notes=b.notes)
        return assess(episode, self.task, backends, self.context)

    def _wait_pending(self) -> None:
        """Wait for the updates still in flight, at most the semantic stage's deadline
        (``deadline_s`` of its fallback wrapper, if any): one not done by then is
        asked for again by the final trace, within the same deadline."""
        limit = getattr(self.backends.semantic, "deadline_s", None)
        end = None if not isinstance(limit, int | float) else time.monotonic() + limit
        for f in list(self._pending.values()):
            left = None if end is None else max(0.0, end - time.monotonic())
            with contextlib.suppress(Exception):  # a failed update is recomputed below
                f.result(timeout=left)
