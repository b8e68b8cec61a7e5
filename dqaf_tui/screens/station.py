"""What the screens ask of the app: the queue model, decisions, navigation.

Screens stay thin: they display what the station gives them and forward keys to it.
The app implements this protocol (screens never import the app module).
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import Protocol

from dqaf_tui.episode import EpisodeState
from dqaf_tui.report import Assessment
from dqaf_tui.store import Store
from dqaf_tui.watch.queue_model import QueueModel, QueueRow, load_row

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class EpisodeDetail:
    """One episode as the episode screen shows it."""

    row: QueueRow
    assessment: Assessment | None
    problem: str | None = None
    """Why the assessment cannot be shown (unreadable report), when it cannot."""


def decidable(row: QueueRow | None) -> bool:
    """Whether the keys ``a``/``r`` apply to ``row``: it has an assessment, or it failed
    (a failed take can be marked for redo; accepting it is refused with a message, see
    :meth:`Station.decide`)."""
    return row is not None and (row.assessed or row.state == EpisodeState.FAILED)


class DetailReader:
    """Makes an episode's detail from its queue row. Validated reports are kept by
    assessment id (an assessment never changes), the newest ``size`` of them, so
    stepping back and forth through the queue parses each once. Thread-safe."""

    def __init__(self, size: int = 32) -> None:
        self._cache: OrderedDict[int, Assessment] = OrderedDict()
        self._lock = threading.Lock()
        self._size = size

    def read(self, store: Store, key: str) -> EpisodeDetail | None:
        """``key``'s detail as the store has it now (call it off the UI thread)."""
        row = load_row(store, key)
        return None if row is None else self.detail(row)

    def detail(self, row: QueueRow) -> EpisodeDetail:
        """The detail of ``row`` (its report already loaded): the report is validated
        once per assessment id, a sub-millisecond pydantic pass, so a row in memory
        can be shown without waiting for the store."""
        if row.assessment_id is None or row.report is None:
            return EpisodeDetail(row, None)
        with self._lock:
            a = self._cache.get(row.assessment_id)
        if a is None:
            try:
                a = Assessment.model_validate(row.report)
            except ValueError as exc:  # pydantic's ValidationError: a report we cannot show
                logger.warning("assessment %s of %s cannot be shown: %s", row.assessment_id,
                               row.key, exc)
                return EpisodeDetail(row, None, f"unreadable report ({exc.__class__.__name__})")
            with self._lock:
                self._cache[row.assessment_id] = a
                while len(self._cache) > self._size:
                    self._cache.popitem(last=False)
        return EpisodeDetail(row, a)


class Station(Protocol):
    model: QueueModel
    plan: list[str]

    def decide(self, key: str, action: str) -> None:
        """Record ``action`` (accept, redo, undo) for ``key``; redo asks for a reason.
        A take without an assessment can be marked for redo (the decision refers to
        no assessment) but not accepted: that is refused with a message."""

    def open_episode(self, key: str) -> None:
        """Show the episode screen of ``key``."""

    def open_latest(self) -> None:
        """Show the newest assessed episode."""

    async def load_detail(self, key: str) -> EpisodeDetail | None:
        """The detail of ``key`` as the store has it (read off the UI thread), None if
        unknown."""

    def detail_now(self, key: str) -> EpisodeDetail | None:
        """The detail of ``key`` from the queue model, without reading the store (None
        if the model has no row for it): what a screen can show at once, before
        :meth:`load_detail` confirms it."""

    def feedback_displayed(self, key: str, assessment_id: int) -> None:
        """The episode screen has shown this assessment and its feedback."""
