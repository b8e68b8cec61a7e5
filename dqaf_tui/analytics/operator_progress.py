"""An operator's progress as plain data, for the operator progress screen.

Built from the analytics records (:mod:`dqaf_tui.analytics.records`: one per episode,
in time order) with the analytics' own statistics, nothing recomputed here:

- **views**: one per operator x task with assessed, non-expert episodes, in the order
  of the study table (:func:`~dqaf_tui.analytics.table.group_order`). The feedback
  condition is pooled: the screen follows the operator's practice as it happens, and
  undecided episodes (condition ``unknown``) count as much as decided ones.
- **summary**: the study table's row of the view (:func:`~dqaf_tui.analytics.table.
  build_table`): episodes, success rate, mean +- SEM of score, major errors, time.
- **per episode**: score, major and minor errors, completion time, and the learning
  curve's 5-episode trailing rolling averages (:func:`~dqaf_tui.analytics.curves.
  build_curves`) of score, major errors and time.
- **recurring issues**: over the last :data:`ISSUE_WINDOW` episodes of the view, each
  (metric, subtask) of a MAJOR evidence item counts once per episode it appears in;
  the most frequent first (ties: the most recently seen first, then by name). Each
  carries the ``change`` of the newest feedback item citing such an evidence item.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from dqaf_tui.analytics.curves import Series, build_curves
from dqaf_tui.analytics.records import UNKNOWN, EpisodeRecord, assessed
from dqaf_tui.analytics.table import GroupRow, build_table
from dqaf_tui.sources.detect import natural_key

if TYPE_CHECKING:
    from dqaf_tui.store import Store

ISSUE_WINDOW = 10
MAX_ISSUES = 3


@dataclass(frozen=True)
class EpisodeLine:
    """One episode of a view; ``*_avg`` are the rolling averages up to it."""

    number: int
    key: str
    score: float | None
    major: float | None
    minor: int | None
    duration_s: float | None
    verdict: str | None
    score_avg: float | None
    major_avg: float | None
    duration_avg: float | None


@dataclass(frozen=True)
class Issue:
    """A (metric, subtask) of major evidence items, in ``count`` of ``window`` episodes."""

    metric: str
    subtask: int | None
    subtask_name: str | None
    count: int
    window: int
    change: str | None = None

    @property
    def title(self) -> str:
        where = f" during “{self.subtask_name}”" if self.subtask_name else ""
        if self.window == 1:
            return f"{self.metric}{where} — in the only episode"
        return f"{self.metric}{where} — {self.count} of the last {self.window} episodes"


@dataclass(frozen=True)
class OperatorProgress:
    """One view: an operator's episodes of one task (``task`` None: no episode yet)."""

    operator: str
    task: str | None = None
    summary: GroupRow | None = None
    lines: tuple[EpisodeLine, ...] = ()
    issues: tuple[Issue, ...] = field(default=())

    @property
    def empty(self) -> bool:
        return not self.lines

    @property
    def latest(self) -> EpisodeLine | None:
        return self.lines[-1] if self.lines else None


def _subtask(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def major_items(record: EpisodeRecord) -> dict[tuple[str, int | None], set[str]]:
    """(metric, subtask) -> ids of the record's MAJOR evidence items."""
    out: dict[tuple[str, int | None], set[str]] = {}
    for e in record.evidence:
        metric = e.get("metric")
        if e.get("severity") == "major" and isinstance(metric, str) and metric:
            out.setdefault((metric, _subtask(e.get("subtask"))), set()).add(str(e.get("id")))
    return out


def _change(record: EpisodeRecord, ids: set[str]) -> str | None:
    """The ``change`` of the first feedback item citing one of ``ids``."""
    items = record.report.get("feedback")
    for f in items if isinstance(items, list) else []:
        if not isinstance(f, dict) or not isinstance(f.get("change"), str):
            continue
        cited = f.get("evidence")
        if isinstance(cited, list) and ids & {str(c) for c in cited} and f["change"].strip():
            return str(f["change"]).strip()
    return None


def _subtask_name(record: EpisodeRecord, subtask: int | None) -> str | None:
    if subtask is None:
        return None
    plan = record.report.get("plan")
    if isinstance(plan, list) and 1 <= subtask <= len(plan) and isinstance(plan[subtask - 1],
                                                                          str):
        return str(plan[subtask - 1])
    return f"subtask {subtask}"


def recurring_issues(records: Sequence[EpisodeRecord], window: int = ISSUE_WINDOW,
                     top: int = MAX_ISSUES) -> tuple[Issue, ...]:
    """The top recurring major issues of ``records`` (time order; see the docstring)."""
    recent = list(records)[-window:]
    seen: dict[tuple[str, int | None], dict[str, Any]] = {}
    for i, record in enumerate(recent):
        for key, ids in major_items(record).items():
            entry = seen.setdefault(key, {"count": 0, "change": None})
            entry["count"] += 1
            entry["last"] = i
            entry["name"] = _subtask_name(record, key[1])
            entry["change"] = _change(record, ids) or entry["change"]
    order = sorted(seen, key=lambda k: (-seen[k]["count"], -seen[k]["last"], k[0],
                                        -1 if k[1] is None else k[1]))
    return tuple(Issue(k[0], k[1], seen[k]["name"], seen[k]["count"], len(recent),
                       seen[k]["change"]) for k in order[:top])


def _lines(series: Series, records: dict[str, EpisodeRecord]) -> tuple[EpisodeLine, ...]:
    v = series.values
    score_avg, major_avg = series.rolling("score"), series.rolling("major")
    time_avg = series.rolling("duration_s")
    return tuple(
        EpisodeLine(number=i + 1, key=key, score=v["score"][i], major=v["major"][i],
                    minor=records[key].minor, duration_s=v["duration_s"][i],
                    verdict=records[key].verdict, score_avg=score_avg[i],
                    major_avg=major_avg[i], duration_avg=time_avg[i])
        for i, key in enumerate(series.keys))


def progress_views(records: Sequence[EpisodeRecord], operator: str | None,
                   ) -> tuple[list[OperatorProgress], int]:
    """Every view of ``records`` (time order) and the index of the one to show first:
    ``operator``'s most recent task, or an empty view of ``operator`` put in its place
    among the others when it has no assessed episode."""
    operator = operator or UNKNOWN
    pooled = [replace(r, decision=None) for r in assessed(records, include_experts=False)]
    by_key = {r.key: r for r in pooled}
    curves = {(s.operator, s.task): s for s in build_curves(pooled)}
    views = []
    for row in build_table(pooled):
        series = curves[(row.operator, row.task)]
        members = [by_key[key] for key in series.keys]
        views.append(OperatorProgress(row.operator, row.task, row, _lines(series, by_key),
                                      recurring_issues(members)))
    mine = [r for r in pooled if r.operator == operator]
    if mine:
        latest_task = mine[-1].task
        return views, next(i for i, v in enumerate(views)
                           if (v.operator, v.task) == (operator, latest_task))
    at = sum(1 for v in views if natural_key(v.operator) < natural_key(operator))
    views.insert(at, OperatorProgress(operator))
    return views, at


def read_views(store: Store, operator: str | None) -> tuple[list[OperatorProgress], int]:
    """:func:`progress_views` of every episode in ``store`` (call it off the UI thread)."""
    from dqaf_tui.analytics.records import load_records

    return progress_views(load_records(store), operator)
