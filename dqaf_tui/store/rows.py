"""What the store hands out: episode states, decision actions, rows, and store errors.

Rows are frozen dataclasses, built from SQLite rows by the ``from_sql`` constructors.
Times are timezone-aware UTC datetimes; in the database they are ISO-8601 text of fixed
width (``2025-03-01T12:00:00.000000+00:00``), so comparing the text compares the times.
"""

from __future__ import annotations

import json
import sqlite3
from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

from dqaf_tui.episode import EpisodeState
from dqaf_tui.errors import DqafError


class DecisionAction(StrEnum):
    """What the operator decided: keep the episode, record it again, or take back."""

    ACCEPT = "accept"
    REDO = "redo"
    UNDO = "undo"


class StoreError(DqafError):
    """The state database cannot do what was asked (named in the message)."""


class UnknownEpisode(StoreError):
    """The episode key is not in the store."""

    def __init__(self, key: str) -> None:
        self.key = key
        super().__init__(f"episode {key!r} is not in the store")


class NothingToUndo(StoreError):
    """An undo was asked for an episode whose decisions are all undone already."""

    def __init__(self, key: str) -> None:
        self.key = key
        super().__init__(f"episode {key!r} has no decision left to undo")


def to_sql_time(moment: datetime) -> str:
    """``moment`` as fixed-width UTC ISO-8601 text. A naive datetime is local time."""
    return moment.astimezone(UTC).isoformat(timespec="microseconds")


def from_sql_time(text: str) -> datetime:
    """The inverse of :func:`to_sql_time`."""
    return datetime.fromisoformat(text)


@dataclass(frozen=True, slots=True)
class EpisodeRow:
    """One episode as the store knows it. ``key`` is its path relative to the
    recordings root (POSIX separators); ``path`` is absolute."""

    key: str
    path: str
    fingerprint: str
    format: str
    task: str | None
    operator: str | None
    state: EpisodeState
    failure_reason: str | None
    first_seen: datetime
    updated: datetime
    duration_s: float | None
    frames: int | None

    @classmethod
    def from_sql(cls, row: sqlite3.Row) -> EpisodeRow:
        return cls(
            key=row["key"], path=row["path"], fingerprint=row["fingerprint"],
            format=row["format"], task=row["task"], operator=row["operator"],
            state=EpisodeState(row["state"]), failure_reason=row["failure_reason"],
            first_seen=from_sql_time(row["first_seen"]),
            updated=from_sql_time(row["updated"]),
            duration_s=row["duration_s"], frames=row["frames"],
        )


@dataclass(frozen=True, slots=True)
class AssessmentRow:
    """One assessment of one episode: the full report and its summary columns.

    ``fingerprint`` is the content fingerprint the report was computed from;
    ``schema_version`` is the report's own ``schema_version`` field."""

    id: int
    episode_key: str
    fingerprint: str
    schema_version: int
    tool_version: str
    created: datetime
    score: float | None
    telemetry_score: float | None
    verdict: str | None
    major: int | None
    minor: int | None
    report: dict[str, Any]

    @classmethod
    def from_sql(cls, row: sqlite3.Row) -> AssessmentRow:
        return cls(
            id=row["id"], episode_key=row["key"], fingerprint=row["fingerprint"],
            schema_version=row["schema_version"], tool_version=row["tool_version"],
            created=from_sql_time(row["created"]), score=row["score"],
            telemetry_score=row["telemetry_score"], verdict=row["verdict"],
            major=row["major"], minor=row["minor"], report=json.loads(row["report"]),
        )


@dataclass(frozen=True, slots=True)
class DecisionRow:
    """One entry of the append-only decision log.

    ``undoes`` is set on ``undo`` entries only: the id of the decision it cancels.
    ``feedback_shown`` says whether the operator had seen the feedback before deciding.
    """

    id: int
    episode_key: str
    assessment_id: int | None
    action: DecisionAction
    operator: str
    task: str | None
    reason: str | None
    time: datetime
    feedback_shown: bool
    undoes: int | None

    @classmethod
    def from_sql(cls, row: sqlite3.Row) -> DecisionRow:
        return cls(
            id=row["id"], episode_key=row["key"], assessment_id=row["assessment_id"],
            action=DecisionAction(row["action"]), operator=row["operator"],
            task=row["task"], reason=row["reason"], time=from_sql_time(row["time"]),
            feedback_shown=bool(row["feedback_shown"]), undoes=row["undoes"],
        )
