"""What the queue shows, as plain data: one row per episode, filtered and sorted.

Rows are read from the store (:func:`load_row`, :func:`load_rows`; call them off the UI
thread, they parse stored reports). The :class:`QueueModel` adds what only the running
session knows (live progress, alerts, errors) and gives the visible order. Nothing here
draws: the queue screen and its table render it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import TYPE_CHECKING, Any, Literal

from dqaf_tui.analysis.metrics import texts_of
from dqaf_tui.episode import EpisodeState
from dqaf_tui.events import (
    Alert,
    Assessed,
    BackendsChanged,
    Discovered,
    EngineError,
    Event,
    LiveUpdate,
    Notice,
    StateChanged,
)
from dqaf_tui.verdict_style import verdict_label
from dqaf_tui.watch.provisional import is_provisional

if TYPE_CHECKING:
    from dqaf_tui.store import Store

SortKey = Literal["newest", "oldest", "id", "score", "state"]
SORT_KEYS: tuple[SortKey, ...] = ("newest", "oldest", "id", "score", "state")
MAX_ALERTS = 20


@dataclass(frozen=True)
class QueueRow:
    """One episode in the queue. ``decision`` is the decision in force (None =
    undecided); ``assessment_id`` the current assessment, if any."""

    key: str
    path: str = ""
    task: str | None = None
    state: EpisodeState = EpisodeState.DISCOVERED
    reason: str | None = None
    duration_s: float | None = None
    frames: int | None = None
    first_seen: datetime | None = None
    assessment_id: int | None = None
    score: float | None = None
    verdict: str | None = None
    major: int | None = None
    minor: int | None = None
    decision: str | None = None
    decided_by: str | None = None
    report: dict[str, Any] | None = field(default=None, repr=False, compare=False)

    @property
    def assessed(self) -> bool:
        return self.assessment_id is not None

    def search_text(self) -> str:
        """Lower-case text the filter matches against: the row's key, task, state,
        verdict, decision and failure reason, and the words the queue shows for them
        ("pass, 2 to fix", "cannot judge: redo", "provisional", "cut off")."""
        report = self.report or {}
        label = verdict_label(self.verdict, self.major, report.get("verdict_basis"))
        shown = [label.short if label is not None else ""]
        provisional = self.report is not None and is_provisional(self.report) \
            and self.state in (EpisodeState.ANALYZING, EpisodeState.ASSESSED)
        if provisional:  # as the state cell reads
            shown.append("provisional")
        elif self.state == EpisodeState.ASSESSED \
                and (report.get("episode") or {}).get("status") == "aborted":
            shown.append("cut off")
        parts = [self.key, self.task or "", self.state, self.verdict or "",
                 self.decision or "undecided", self.reason or "", *shown]
        return " ".join(parts).lower()


def load_row(store: Store, key: str) -> QueueRow | None:
    """The queue row of ``key`` from the store (None if the store has never seen it)."""
    ep = store.episode(key)
    if ep is None:
        return None
    latest = store.latest_assessment(key)
    decision = store.current_decision(key)
    row = QueueRow(key=ep.key, path=ep.path, task=ep.task, state=EpisodeState(ep.state),
                   reason=ep.failure_reason, duration_s=ep.duration_s, frames=ep.frames,
                   first_seen=ep.first_seen)
    if latest is not None:
        row = replace(row, assessment_id=latest.id, score=latest.score,
                      verdict=latest.verdict, major=latest.major, minor=latest.minor,
                      report=latest.report)
    if decision is not None:
        row = replace(row, decision=str(decision.action), decided_by=decision.operator)
    return row


def load_rows(store: Store, keys: Iterable[str] | None = None) -> dict[str, QueueRow]:
    """Rows of ``keys`` (default: every episode in the store)."""
    if keys is None:
        keys = [ep.key for ep in store.episodes()]
    rows = {}
    for key in keys:
        row = load_row(store, key)
        if row is not None:
            rows[key] = row
    return rows


def _sort_key(sort: SortKey, row: QueueRow) -> tuple[Any, ...]:
    seen = row.first_seen.timestamp() if row.first_seen else float("inf")
    if sort in ("newest", "oldest"):
        return (seen, row.key)
    if sort == "score":  # worst first, unassessed last
        return (row.score is None, row.score or 0.0, row.key)
    if sort == "state":
        return (row.state, row.key)
    return (row.key,)


@dataclass(frozen=True)
class Applied:
    """What applying one engine event changed, for the UI to act on."""

    key: str | None = None
    """The episode whose row changed (re-read it from the store)."""
    notice: tuple[str, str, str] | None = None
    """(message, title, severity) to show the operator."""
    live_only: bool = False
    """Only live data changed (an alert): no row to re-read."""
    assessed: bool = False
    backends: str | None = None


@dataclass
class QueueModel:
    """Every known row plus the session's live data; :meth:`visible` is the order shown."""

    rows: dict[str, QueueRow] = field(default_factory=dict)
    live: dict[str, LiveUpdate] = field(default_factory=dict)
    alerts: dict[str, list[Alert]] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    filter_text: str = ""
    sort: SortKey = "newest"
    told: set[tuple[str, str]] = field(default_factory=set)
    """(episode, error) pairs already told to the operator: the engine reports one
    failure twice (a state change and an error event), and again after a restart."""

    def load(self, rows: Iterable[QueueRow]) -> None:
        """Put the rows read at start-up. A failure they record was told when it
        happened: the same error found again (the engine retries) is not told again."""
        for row in rows:
            self.put(row)
            if row.state == EpisodeState.FAILED and row.reason:
                self.told.add((row.key, row.reason))

    def _tell(self, key: str | None, message: str) -> tuple[str, str, str] | None:
        """The notice of an error, once per episode and message (engine-wide errors,
        without an episode, every time)."""
        if key is not None:
            if (key, message) in self.told:
                return None
            self.told.add((key, message))
        return (message, key or "engine", "error")

    def put(self, row: QueueRow) -> None:
        """Store a row; live data ends once the episode is no longer recording."""
        self.rows[row.key] = row
        if row.state not in (EpisodeState.RECORDING, EpisodeState.DISCOVERED):
            self.live.pop(row.key, None)

    def set_state(self, key: str, state: EpisodeState, reason: str | None = None) -> None:
        """Apply a state change before the store is read again (shown at once)."""
        row = self.rows.get(key) or QueueRow(key=key)
        self.put(replace(row, state=state, reason=reason))

    def add_alert(self, alert: Alert) -> None:
        if alert.episode is None:
            return
        items = self.alerts.setdefault(alert.episode, [])
        items.append(alert)
        del items[:-MAX_ALERTS]

    def apply(self, ev: Event) -> Applied:
        """Apply an engine event (other than live progress) before the store is read
        again, so the row shows it at once; say what the UI should do about it."""
        key = ev.episode
        if isinstance(ev, BackendsChanged):
            return Applied(backends=f"{ev.semantic} · {ev.feedback}")
        if isinstance(ev, Notice):
            return Applied(notice=(ev.message, "watching", ev.severity))
        if isinstance(ev, EngineError):
            if key:
                self.errors[key] = ev.message
            return Applied(key=key, notice=self._tell(key, ev.message))
        if key is None:
            return Applied()
        if isinstance(ev, Discovered):
            # the engine's state wins over a row read before it looked (which may hold
            # a `recording` left by an earlier run: a found recording is queued)
            row = self.rows.get(key)
            self.put(QueueRow(key=key, path=ev.path, task=ev.task, state=ev.state)
                     if row is None else replace(row, state=ev.state))
        elif isinstance(ev, StateChanged):
            self.set_state(key, ev.state, ev.reason)
            if ev.state == EpisodeState.FAILED:
                self.errors[key] = ev.reason or "analysis failed"
                return Applied(key=key, notice=self._tell(key, self.errors[key]))
        elif isinstance(ev, Alert):
            self.add_alert(ev)
            return Applied(key=key, notice=(f"{texts_of(ev.metric).short}: {ev.message}", key,
                                            "warning"), live_only=True)
        elif isinstance(ev, Assessed):
            self.errors.pop(key, None)
            return Applied(key=key, assessed=True)
        return Applied(key=key)

    def add_live(self, updates: dict[str, LiveUpdate]) -> set[str]:
        """Store the newest live updates; returns the keys that had no row yet."""
        unknown = {key for key in updates if key not in self.rows}
        for key in unknown:
            self.rows[key] = QueueRow(key=key, state=EpisodeState.RECORDING)
        self.live.update(updates)
        return unknown

    def cycle_sort(self) -> SortKey:
        self.sort = SORT_KEYS[(SORT_KEYS.index(self.sort) + 1) % len(SORT_KEYS)]
        return self.sort

    def visible(self) -> list[QueueRow]:
        """The rows matching every word of the filter, in the chosen order."""
        words = self.filter_text.lower().split()
        rows = [r for r in self.rows.values()
                if all(w in r.search_text() for w in words)]
        rows.sort(key=lambda r: _sort_key(self.sort, r), reverse=self.sort == "newest")
        return rows

    def neighbour(self, key: str, step: int) -> str | None:
        """The key ``step`` rows from ``key`` in the visible order (None past either end)."""
        keys = [r.key for r in self.visible()]
        if key not in keys:
            return keys[0] if keys else None
        i = keys.index(key) + step
        return keys[i] if 0 <= i < len(keys) else None

    def latest_assessed(self) -> str | None:
        """The most recently discovered episode that has an assessment."""
        assessed = [r for r in self.rows.values() if r.assessed]
        if not assessed:
            return None
        return max(assessed, key=lambda r: _sort_key("newest", r)).key

    def recording(self) -> str | None:
        """The episode with live data most recently updated, if any."""
        if not self.live:
            return None
        return max(self.live.values(), key=lambda u: u.time).episode
