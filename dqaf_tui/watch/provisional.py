"""The provisional assessment of a take that just ended, and the feedback started on it.

When a take recorded while watching ends, the model stages still owe the final VLM
update (and any update still in flight) and the LLM's feedback: seconds. The watcher
does not wait for them to show a result:

1. the *provisional* assessment is the ordinary ``assess`` with every VLM update
   computed during recording, the kinematic update wherever a VLM update is still
   missing (:class:`ProvisionalSemantic`, ``source="kinematic"``, as a fallback would
   give), and the template feedback. It is complete (score, verdict, evidence, trace,
   feedback) and stored at once, its provenance notes starting with ``provisional:``
   (:data:`PREFIX`, :func:`is_provisional`);
2. the LLM feedback is asked for at the same moment, on the provisional assessment's
   evidence, while the final VLM update is computed (:class:`SpeculativeFeedback`);
3. the *final* assessment is ``assess`` with the final update. When its evidence
   (:func:`evidence_key`: every item's id, kind, metric, severity, status, window and
   subtask, and whether the plan was completed) is that of the provisional one, the
   feedback already asked for is used, checked against the final assessment
   (``validate_feedback``, repaired from the templates if needed); otherwise the
   feedback is asked for again on the final evidence. The final assessment is stored
   as a new assessment: the store keeps both.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from concurrent.futures import Future
from typing import Any

from dqaf_tui.analysis.backends import (
    FeedbackWriter,
    NotesLog,
    SemanticBackend,
    log_of,
    served_by,
)
from dqaf_tui.analysis.feedback import TemplateFeedback
from dqaf_tui.analysis.feedback_validation import repair_feedback, validate_feedback
from dqaf_tui.analysis.pipeline import Backends
from dqaf_tui.episode import Episode
from dqaf_tui.llm.guard import Breaker
from dqaf_tui.report import Assessment, FeedbackItem, SemanticUpdate
from dqaf_tui.task import Task

PREFIX = "provisional:"


def provisional_note(vlm_pending: bool, feedback_pending: bool, queued: bool = False) -> str:
    """The provenance note of a provisional assessment, naming what is pending;
    ``queued``: the model stages have not started on this take (a take of the backlog,
    ``watch.work_queue``), rather than still being computed."""
    what = " and ".join(w for w, pending in (
        ("the VLM's progress" if queued else "the final VLM update", vlm_pending),
        ("the model's feedback", feedback_pending)) if pending) or "the model stages"
    are = "are" if vlm_pending and feedback_pending else "is"
    when = (f"{are} still to come (the takes recorded while watching go first)" if queued
            else f"{are} still being computed")
    return (f"{PREFIX} {what} {when}; until then kinematic progress stands in for missing "
            "VLM updates and the feedback is the template's; this assessment is replaced "
            "by the final one")


def skipping(stage: object) -> bool:
    """True when ``stage``'s model server is skipped now (its circuit breaker is open)."""
    breaker = getattr(stage, "breaker", None)
    return isinstance(breaker, Breaker) and breaker.skipping


def pending_stages(backends: Backends) -> tuple[bool, bool]:
    """(a model semantic stage, ``vlm:<model>`` with its fallback, owes updates; a model
    feedback writer owes the feedback), each unless its server is being skipped: what
    a provisional assessment would leave pending."""
    sem, fb = backends.semantic, backends.feedback
    vlm = sem is not None and sem.name.startswith("vlm:") and not skipping(sem)
    return vlm, not isinstance(fb, TemplateFeedback) and not skipping(fb)


def is_provisional(report: Mapping[str, Any]) -> bool:
    """True for a stored report (``Assessment.model_dump(mode="json")``) that is the
    provisional assessment of its take."""
    prov = report.get("provenance")
    notes = prov.get("notes", []) if isinstance(prov, Mapping) else []
    return any(isinstance(n, str) and n.startswith(PREFIX) for n in notes)


def _tkey(t: float) -> float:
    return round(t, 6)


class ProvisionalSemantic:
    """The VLM updates already computed (``done``: time -> update), the kinematic
    ``stand_in``'s update (``source="kinematic"``) at every other time; without a
    stand-in (a task with no reference) the other times are left out, as a fallback
    wrapper without a fallback leaves a failed update out."""

    def __init__(self, name: str, done: Mapping[float, SemanticUpdate],
                 stand_in: SemanticBackend | None) -> None:
        self.name = name
        self.done = dict(done)
        self.stand_in = stand_in

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        out = self.trace(episode, task, [t])
        if not out:
            raise LookupError(f"no update at t = {t:g} s yet")
        return out[0]

    def trace(self, episode: Episode, task: Task, times: Sequence[float]) -> list[SemanticUpdate]:
        missing = [t for t in times if _tkey(t) not in self.done]
        filled: dict[float, SemanticUpdate] = {}
        if missing and self.stand_in is not None:
            filled = dict(zip((_tkey(t) for t in missing),
                              self.stand_in.trace(episode, task, missing), strict=True))
        out = []
        for t in times:
            k = _tkey(t)
            if k in self.done:
                out.append(self.done[k])
            elif k in filled:
                out.append(filled[k].model_copy(update={"source": "kinematic"}))
        return out


def evidence_key(a: Assessment) -> tuple[object, ...]:
    """What the feedback is written from, for comparing two assessments of one take."""
    return (a.plan_completed, tuple((e.id, e.kind, e.metric, e.severity, e.status,
                                     e.t_start, e.t_end, e.subtask) for e in a.evidence))


class SpeculativeFeedback:
    """A feedback writer whose answer for ``guess`` was asked for in advance (module
    docstring, step 2); ``inner`` is the session's writer (the model's, with its
    fallback). ``reused`` / ``redone`` say afterwards which way :meth:`write` went."""

    def __init__(self, inner: FeedbackWriter, guess: Assessment, task: Task) -> None:
        self.inner = inner
        self.name = inner.name
        self.guess = guess
        self.reused = self.redone = False
        self._future: Future[list[FeedbackItem]] = Future()
        # a daemon thread: a call still waiting for a silent server never holds up exit
        threading.Thread(target=self._ask, args=(guess, task), name="dqaf-feedback",
                         daemon=True).start()

    def _ask(self, guess: Assessment, task: Task) -> None:
        if not self._future.set_running_or_notify_cancel():
            return
        try:
            self._future.set_result(self.inner.write(guess, task))
        except BaseException as e:  # handed to write(), which asks again
            self._future.set_exception(e)

    @property
    def log(self) -> NotesLog | None:
        return log_of(self.inner)

    def name_for(self, episode: object) -> str:
        return served_by(self.inner, episode, self.inner.name)

    def write(self, assessment: Assessment, task: Task) -> list[FeedbackItem]:
        """The feedback asked for in advance when ``assessment``'s evidence is the
        guess's (checked, repaired if needed), else a new answer from ``inner``."""
        if evidence_key(assessment) != evidence_key(self.guess):
            self.redone = True
            return self.inner.write(assessment, task)
        try:
            items = self._future.result()
        except Exception:  # the writer has its own fallback; a bug: ask again
            self.redone = True
            return self.inner.write(assessment, task)
        self.reused = True
        if validate_feedback(items, assessment):
            items = repair_feedback(items, assessment, TemplateFeedback(), task=task)
        return items

    def wait(self, timeout: float | None = None) -> None:
        """Wait for the answer asked for in advance (used or not)."""
        self._future.exception(timeout)
