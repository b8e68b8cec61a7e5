"""The study table (paper, Table I): one row per operator x task x feedback condition.

For each group of n assessed episodes:

- **completion time**: the episode duration ``episode.duration_s`` in seconds;
- **quality score**: the stored joint score ``q`` in [0, 10];
- **major error count**: the stored ``errors.major``;

each as mean +- standard error of the mean, ``SEM = s / sqrt(n)`` with ``s`` the sample
standard deviation (``ddof = 1``). For ``n = 1`` the SEM is undefined: it is ``None``
(JSON ``null``) and the row says so.

- **success rate**: ``100 * (number of episodes with verdict "pass") / n`` in percent.
  The paper calls an episode successful when its total major error count is three or
  less; the stored verdict is exactly that rule (``major <= 3``) plus, where a semantic
  trace exists, the plan was completed (``docs/method.md``, "Verdict"), so the stored
  verdict is used as is.

Groups are kept apart by the feedback condition of each episode's current decision
(``feedback`` / ``no_feedback`` / ``unknown``, see :mod:`.records`). Episodes without an
operator group as ``unknown``. Expert episodes are left out unless asked for. Rows are
sorted by operator, task, condition.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from dqaf_tui.analytics.records import EpisodeRecord, assessed
from dqaf_tui.sources.detect import natural_key

CONDITION_ORDER = {"feedback": 0, "no_feedback": 1, "unknown": 2}


@dataclass(frozen=True)
class MeanSem:
    """Mean and standard error of the mean of ``n`` values (``sem`` None if n < 2)."""

    mean: float | None
    sem: float | None
    n: int

    def as_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "sem": self.sem, "n": self.n}

    def text(self, digits: int = 2) -> str:
        if self.mean is None:
            return "-"
        if self.sem is None:
            return f"{self.mean:.{digits}f} (n=1)"
        return f"{self.mean:.{digits}f} ± {self.sem:.{digits}f}"


def mean_sem(values: Sequence[float]) -> MeanSem:
    """Mean and ``SEM = std(ddof=1) / sqrt(n)`` of ``values``; None where undefined."""
    n = len(values)
    if n == 0:
        return MeanSem(None, None, 0)
    mean = math.fsum(values) / n
    if n == 1:
        return MeanSem(mean, None, 1)
    var = math.fsum((v - mean) ** 2 for v in values) / (n - 1)
    return MeanSem(mean, math.sqrt(var) / math.sqrt(n), n)


@dataclass(frozen=True)
class GroupRow:
    """One row of the table."""

    operator: str
    task: str
    condition: str
    n: int
    completion_time: MeanSem
    score: MeanSem
    major: MeanSem
    n_pass: int
    keys: tuple[str, ...]

    @property
    def success_rate(self) -> float | None:
        """Percent of the group's episodes whose verdict is ``pass``."""
        return 100.0 * self.n_pass / self.n if self.n else None

    def as_dict(self) -> dict[str, Any]:
        return {"operator": self.operator, "task": self.task, "condition": self.condition,
                "n": self.n, "completion_time_s": self.completion_time.as_dict(),
                "score": self.score.as_dict(), "major_errors": self.major.as_dict(),
                "n_pass": self.n_pass, "success_rate_pct": self.success_rate,
                "episodes": list(self.keys)}


def group_key(r: EpisodeRecord) -> tuple[str, str, str]:
    return r.operator, r.task, r.condition


def group_order(k: tuple[str, str, str]) -> tuple[Any, ...]:
    return natural_key(k[0]), natural_key(k[1]), CONDITION_ORDER.get(k[2], 9), k[2]


def _values(records: Sequence[EpisodeRecord], attr: str) -> list[float]:
    out = []
    for r in records:
        v = getattr(r, attr)
        if v is not None:
            out.append(float(v))
    return out


def build_table(records: Sequence[EpisodeRecord], include_experts: bool = False,
                ) -> list[GroupRow]:
    """The table over the assessed ``records`` (see the module docstring)."""
    groups: dict[tuple[str, str, str], list[EpisodeRecord]] = {}
    for r in assessed(records, include_experts):
        groups.setdefault(group_key(r), []).append(r)
    rows = []
    for k in sorted(groups, key=group_order):
        members = groups[k]
        rows.append(GroupRow(
            operator=k[0], task=k[1], condition=k[2], n=len(members),
            completion_time=mean_sem(_values(members, "duration_s")),
            score=mean_sem(_values(members, "score")),
            major=mean_sem(_values(members, "major")),
            n_pass=sum(1 for r in members if r.verdict == "pass"),
            keys=tuple(r.key for r in members)))
    return rows
