"""The LLM feedback writer: evidence, trace summary, score and coaching in; items out.

Contract (``method.md``, "Cross-modal evidence and feedback"):

- the model gets the task, the plan, the score and verdict, the error counts, every
  evidence item (id, metric, value, threshold, status, severity, window, subtask), a
  summary of the semantic trace and the task's coaching text;
- it answers through a per-assessment schema (``schemas.feedback_answer_model``): at
  most one item per evidence item (1 when there is none, never more than the list's
  cap of 5), evidence ids from an enum of the existing ids, subtask in ``1..L``, times
  inside the episode;
- the items (``source="llm"``) are checked with ``analysis.feedback_validation.
  validate_feedback``; when it finds problems, ``repair_feedback`` repairs or replaces
  the invalid ones with the template writer's items; never more items than the
  evidence supports;
- a take with nothing over a threshold (near risks and idle ends only:
  ``analysis.feedback.within_limits``) opens with the template's positive summary, as
  the template writer's feedback does, so that both backends say "No problems found"
  before the margins to keep;
- a call that yields no valid answer raises :class:`~dqaf_tui.llm.client.LlmError`
  (the fallback wrapper then uses the template writer).
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any

from dqaf_tui.llm.client import OllamaClient, dumps_compact
from dqaf_tui.llm.schemas import feedback_answer_model, schema_of
from dqaf_tui.report import Assessment, FeedbackItem, FeedbackWhere, SemanticUpdate
from dqaf_tui.task import Task

SYSTEM = """You are an expert teleoperation coach for a Unitree G1 humanoid robot. After \
each episode you give the operator short, concrete feedback.
Each item says WHAT went wrong, WHERE (the subtask and time window of its evidence) and \
WHAT TO CHANGE next time, and cites the ids of the evidence items it is based on.
Rules: use only evidence ids from the list; at most {max_items} item(s); take subtask, \
time window and severity from the cited evidence; order by priority: task-completion \
gaps, then anomalies and backtracking, then threshold violations, then near-threshold \
risks. Follow the coaching notes of the task when they apply.
{no_evidence}Answer with one JSON object matching this JSON schema: {schema}"""

NO_EVIDENCE = ("There is no evidence of a problem: write one item that says so and what to "
               "keep doing, for the whole episode, with severity minor and no evidence ids.\n")


def trace_summary(trace: Sequence[SemanticUpdate], plan: Sequence[str]) -> dict[str, Any]:
    """A compact view of the semantic trace: where each subtask began, anomalies, low
    confidence, final progress, and the rows ``[t, progress, subtask, anomaly]``."""
    if not trace:
        return {"available": False}
    starts: dict[int, float] = {}
    for u in trace:
        starts.setdefault(u.subtask, u.t)
    return {
        "available": True,
        "source": sorted({u.source for u in trace}),
        "subtask_start_s": {f"{k}. {plan[k - 1] if 0 < k <= len(plan) else '?'}": t
                            for k, t in sorted(starts.items())},
        "anomalies_at_s": [u.t for u in trace if u.anomaly],
        "low_confidence_at_s": [u.t for u in trace if u.confidence == "low"],
        "final_progress": round(trace[-1].progress, 1),
        "rows": [[round(u.t, 2), round(u.progress), u.subtask, int(u.anomaly)] for u in trace],
    }


def prompt_payload(a: Assessment, task: Task) -> dict[str, Any]:
    """The structured input of the feedback call (everything the model may use)."""
    plan = a.plan or list(task.plan)
    return {
        "task": {"name": task.name, "description": task.description,
                 "plan": {str(k): step for k, step in enumerate(plan, 1)}},
        "episode": {"id": a.episode.id, "duration_s": round(a.episode.duration_s, 2),
                    "status": a.episode.status},
        "quality_score_0_10": round(a.quality.score, 2),
        "telemetry_score_0_10": round(a.quality.telemetry_score, 2),
        "verdict": a.verdict, "errors": a.errors.model_dump(),
        "plan_completed": a.plan_completed,
        "evidence": [e.model_dump(include={"id", "kind", "metric", "value", "threshold",
                                           "status", "severity", "t_start", "t_end",
                                           "subtask", "detail"}, exclude_none=True)
                     for e in a.evidence],
        "semantic_trace": trace_summary(a.semantic_trace, plan),
        "coaching": task.coaching or "(none)",
    }


class LlmFeedback:
    """Feedback writer ``llm:<model>`` (see the module docstring)."""

    def __init__(self, client: OllamaClient, model: str | None = None) -> None:
        self.client = client
        self.model = model or client.settings.feedback_model
        self.name = f"llm:{self.model}"
        self._lock = threading.Lock()
        self.repairs: dict[str, list[str]] = {}

    def max_items(self, assessment: Assessment) -> int:
        """At most one item per evidence item (one when there is none), and no more
        than the feedback list's cap (``analysis.feedback.MAX_ITEMS``)."""
        from dqaf_tui.analysis.feedback import MAX_ITEMS

        return min(MAX_ITEMS, max(1, len(assessment.evidence)))

    def messages(self, assessment: Assessment, task: Task) -> list[dict[str, Any]]:
        model = self._schema(assessment, task)
        system = SYSTEM.format(max_items=self.max_items(assessment),
                               no_evidence="" if assessment.evidence else NO_EVIDENCE,
                               schema=dumps_compact(schema_of(model)))
        return [{"role": "system", "content": system},
                {"role": "user", "content": dumps_compact(prompt_payload(assessment, task))}]

    def _schema(self, a: Assessment, task: Task) -> Any:
        ids = tuple(e.id for e in a.evidence)
        return feedback_answer_model(ids, len(a.plan or task.plan), a.episode.duration_s,
                                     self.max_items(a))

    def write(self, assessment: Assessment, task: Task) -> list[FeedbackItem]:
        """Validated feedback items; raises ``LlmError`` when the model gives none."""
        from dqaf_tui.analysis.feedback import MAX_ITEMS, TemplateFeedback, within_limits
        from dqaf_tui.analysis.feedback_validation import (
            item_limit,
            repair_feedback,
            validate_feedback,
        )

        answer, _ = self.client.chat_structured(
            self.model, self.messages(assessment, task), self._schema(assessment, task),
            label="feedback", episode=assessment.episode.id)
        items = [FeedbackItem(
            what=it.what, where=FeedbackWhere(subtask=it.subtask, t_start=it.t_start,
                                              t_end=it.t_end),
            change=it.change, evidence=list(dict.fromkeys(it.evidence)),
            severity=it.severity, source="llm") for it in answer.items]
        problems = validate_feedback(items, assessment)
        with self._lock:
            self.repairs[assessment.episode.id] = list(problems)
        if problems:
            items = repair_feedback(items, assessment, TemplateFeedback(), task=task)
        items = items[:self.max_items(assessment)]
        if assessment.evidence and within_limits(assessment.evidence) \
                and all(it.evidence for it in items):  # as the template: summary first
            near = {e.id for e in assessment.evidence if e.status == "near"}
            listed = sum(1 for it in items if set(it.evidence) & near)
            items = [TemplateFeedback.summary(assessment, task, listed), *items]
        return items[:item_limit(assessment, MAX_ITEMS)]

    def notes_for(self, episode: str) -> list[str]:
        """Provenance notes: which answer problems were repaired for this episode."""
        with self._lock:
            problems = self.repairs.get(episode, [])
        if not problems:
            return []
        shown = "; ".join(problems[:4]) + (" ..." if len(problems) > 4 else "")
        return [f"feedback: {len(problems)} problem(s) in the model's items repaired "
                f"from the templates ({shown})"]
