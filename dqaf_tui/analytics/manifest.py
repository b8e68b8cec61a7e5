"""Curation manifests: the assessed episodes that pass a filter, one row each.

A row holds the assessment summary (key, path, task, operator, score, telemetry score,
verdict, major and minor error counts, duration, frames, assessment id, tool version)
and the provenance of the decision in force (action, who, when, the assessment it
referred to, whether the feedback had been shown, and ``decision_stale``: the decision
was made on an older assessment than the current one).

Filters (all must hold): ``accepted`` = the current decision is ``accept``;
``min_score`` = score >= Q; ``verdict``; ``task`` and ``operator`` (equal to the recorded
value; a row's ``task``/``operator`` is null when none was recorded); ``experts`` False
drops expert episodes. Episodes without an assessment are never listed.

Order: score descending, then key ascending (episodes without a score last), so equal
scores always come out the same way. Output is a pure function of the store: no time of
the export itself; floats are rounded to 6 decimals and written with Python's shortest
repr, identically in JSONL and CSV; JSON keys in the fixed column order below.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from dqaf_tui.analytics.records import EpisodeRecord, assessed
from dqaf_tui.store import DecisionAction

COLUMNS = ("key", "path", "task", "operator", "score", "telemetry_score", "verdict",
           "major", "minor", "duration_s", "frames", "assessment_id", "tool_version",
           "decision", "decided_by", "decided_at", "decision_assessment_id",
           "decision_stale", "feedback_shown")
FORMATS = ("jsonl", "csv")


@dataclass(frozen=True)
class Filter:
    """Which episodes a manifest lists (None = any)."""

    accepted: bool = False
    min_score: float | None = None
    verdict: str | None = None
    task: str | None = None
    operator: str | None = None
    experts: bool = True

    def keeps(self, r: EpisodeRecord) -> bool:
        return self.why_not(r) is None

    def why_not(self, r: EpisodeRecord) -> str | None:
        """Why the filter leaves ``r`` out, in words (the first condition that fails),
        or None when it keeps it."""
        d = r.decision
        if self.accepted and (d is None or d.action != DecisionAction.ACCEPT):
            return ("no decision (--accepted keeps accepted episodes)" if d is None else
                    f"decision is {d.action.value} (--accepted keeps accepted episodes)")
        if self.min_score is not None and (r.score is None or r.score < self.min_score):
            return f"score {_shown(r.score)} below --min-score {self.min_score:g}"
        if self.verdict is not None and r.verdict != self.verdict:
            return f"verdict {r.verdict} (--verdict {self.verdict})"
        if self.task is not None and r.recorded_task != self.task:
            return f"task {r.recorded_task} (--task {self.task})"
        if self.operator is not None and r.recorded_operator != self.operator:
            return f"operator {r.recorded_operator} (--operator {self.operator})"
        if not self.experts and r.expert:
            return "expert episode (--exclude-experts)"
        return None


def _shown(score: float | None) -> str:
    return "none" if score is None else f"{score:g}"


def _float(value: float | None) -> float | None:
    return None if value is None else round(float(value), 6)


def row_of(r: EpisodeRecord) -> dict[str, Any]:
    """The manifest row of one assessed record, keys in :data:`COLUMNS` order."""
    a, d = r.assessment, r.decision
    assert a is not None
    return {
        "key": r.key, "path": r.path, "task": r.recorded_task,
        "operator": r.recorded_operator,
        "score": _float(a.score), "telemetry_score": _float(a.telemetry_score),
        "verdict": a.verdict, "major": a.major, "minor": a.minor,
        "duration_s": _float(r.duration_s), "frames": r.frames,
        "assessment_id": a.id, "tool_version": a.tool_version,
        "decision": None if d is None else d.action.value,
        "decided_by": None if d is None else d.operator,
        "decided_at": None if d is None else d.time.isoformat(timespec="microseconds"),
        "decision_assessment_id": None if d is None else d.assessment_id,
        "decision_stale": None if d is None else d.assessment_id != a.id,
        "feedback_shown": None if d is None else d.feedback_shown,
    }


def manifest_rows(records: Sequence[EpisodeRecord], flt: Filter) -> list[dict[str, Any]]:
    """The filtered rows, sorted by score descending, then key."""
    kept = [r for r in assessed(records) if flt.keeps(r)]
    kept.sort(key=lambda r: (r.score is None, -(r.score or 0.0), r.key))
    return [row_of(r) for r in kept]


def to_jsonl(rows: Sequence[dict[str, Any]]) -> bytes:
    return b"".join(json.dumps(row, ensure_ascii=False, allow_nan=False).encode() + b"\n"
                    for row in rows)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def to_csv(rows: Sequence[dict[str, Any]]) -> bytes:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for row in rows:
        w.writerow([_cell(row[c]) for c in COLUMNS])
    return buf.getvalue().encode()


def serialize(rows: Sequence[dict[str, Any]], fmt: str) -> bytes:
    if fmt == "jsonl":
        return to_jsonl(rows)
    if fmt == "csv":
        return to_csv(rows)
    raise ValueError(f"unknown manifest format {fmt!r}")
