"""Episodes as the analytics see them: the store's rows folded into one record each.

Definitions used by every analytics command:

- **task**: the task recorded with the episode in the store, else the report's
  ``episode.task``, else ``"unknown"``.
- **operator**: the operator recorded with the episode (``watch --operator``), else the
  report's ``episode.operator``, else ``"unknown"``. The operator who made a decision is
  not used for this: the station may be run by someone else than the teleoperator.
- **condition**: from the episode's *current* decision (the log folded, undone entries
  cancelled): ``feedback`` when its ``feedback_shown`` is true, ``no_feedback`` when
  false, ``unknown`` for an undecided episode.
- **time order**: by the time the store first saw the episode (``first_seen``: when the
  watcher found the recording, or when a batch command first assessed it, which walks
  the tree in path order), ties broken by the natural order of the key
  (``episode_2`` before ``episode_10``).
- **expert episode**: one with a folder named ``experts`` in its path.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path, PurePosixPath
from typing import Any

from dqaf_tui.sources.detect import natural_key
from dqaf_tui.store import AssessmentRow, DecisionRow, EpisodeRow, Store
from dqaf_tui.store.decisions import current_by_episode

UNKNOWN = "unknown"
FEEDBACK = "feedback"
NO_FEEDBACK = "no_feedback"
EXPERTS_DIR = "experts"


def condition_of(decision: DecisionRow | None) -> str:
    """``feedback`` / ``no_feedback`` from the current decision, ``unknown`` without one."""
    if decision is None:
        return UNKNOWN
    return FEEDBACK if decision.feedback_shown else NO_FEEDBACK


def is_expert(key: str, path: str = "") -> bool:
    """True when a folder named ``experts`` is in the episode's key or path."""
    parts = PurePosixPath(key).parts[:-1] + (Path(path).parent.parts if path else ())
    return EXPERTS_DIR in parts


def _section(report: dict[str, Any], name: str) -> dict[str, Any]:
    value = report.get(name)
    return value if isinstance(value, dict) else {}


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


@dataclass(frozen=True)
class EpisodeRecord:
    """One episode with its current assessment (or None) and current decision."""

    episode: EpisodeRow
    assessment: AssessmentRow | None
    decision: DecisionRow | None

    @property
    def key(self) -> str:
        return self.episode.key

    @property
    def path(self) -> str:
        return self.episode.path

    @property
    def first_seen(self) -> datetime:
        return self.episode.first_seen

    @property
    def report(self) -> dict[str, Any]:
        return self.assessment.report if self.assessment is not None else {}

    @property
    def recorded_task(self) -> str | None:
        """The task recorded with the episode or in its report, None if neither."""
        return self.episode.task or _section(self.report, "episode").get("task") or None

    @property
    def recorded_operator(self) -> str | None:
        """The operator recorded with the episode or in its report, None if neither."""
        return (self.episode.operator or _section(self.report, "episode").get("operator")
                or None)

    @property
    def task(self) -> str:
        return self.recorded_task or UNKNOWN

    @property
    def operator(self) -> str:
        return self.recorded_operator or UNKNOWN

    @property
    def condition(self) -> str:
        return condition_of(self.decision)

    @property
    def expert(self) -> bool:
        return is_expert(self.key, self.path)

    @property
    def score(self) -> float | None:
        a = self.assessment
        return None if a is None else a.score

    @property
    def telemetry_score(self) -> float | None:
        a = self.assessment
        return None if a is None else a.telemetry_score

    @property
    def verdict(self) -> str | None:
        a = self.assessment
        return None if a is None else a.verdict

    @property
    def major(self) -> int | None:
        a = self.assessment
        return None if a is None else a.major

    @property
    def minor(self) -> int | None:
        a = self.assessment
        return None if a is None else a.minor

    @property
    def duration_s(self) -> float | None:
        """The episode's duration (the completion time of the paper's Table I)."""
        value = _number(_section(self.report, "episode").get("duration_s"))
        return value if value is not None else self.episode.duration_s

    @property
    def frames(self) -> int | None:
        value = _section(self.report, "episode").get("frames")
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        return self.episode.frames

    @property
    def evidence(self) -> list[dict[str, Any]]:
        items = self.report.get("evidence")
        return [e for e in items if isinstance(e, dict)] if isinstance(items, list) else []


def load_records(store: Store, keys: Iterable[str] | None = None) -> list[EpisodeRecord]:
    """The records of ``keys`` (default: every episode in the store), in time order.
    Keys the store does not know are skipped."""
    wanted = None if keys is None else set(keys)
    decisions = current_by_episode(store.decisions())
    out: list[EpisodeRecord] = []
    for row in store.episodes():
        if wanted is not None and row.key not in wanted:
            continue
        out.append(EpisodeRecord(row, store.latest_assessment(row.key), decisions.get(row.key)))
    return time_order(out)


def time_order(records: Iterable[EpisodeRecord]) -> list[EpisodeRecord]:
    """``records`` sorted by ``first_seen``, then by the natural order of the key."""
    return sorted(records, key=lambda r: (r.first_seen, natural_key(r.key)))


def assessed(records: Sequence[EpisodeRecord], include_experts: bool = True,
             ) -> list[EpisodeRecord]:
    """The records that have an assessment (optionally without expert episodes)."""
    return [r for r in records if r.assessment is not None
            and (include_experts or not r.expert)]
