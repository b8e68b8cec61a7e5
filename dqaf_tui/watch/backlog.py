"""The backlog: the episodes the engine's start-up scan found, until each is settled.

The station treats them apart from the takes recorded while it watches. They do not
open by themselves (one after the other, over whatever the operator is reading), and
they are not announced one by one: once every one of them is assessed or has failed,
:meth:`Backlog.summary` gives the one line that tells the operator.

An episode of the scan that turns out to be still recording (the recorder was running
when the station started) leaves the backlog: it is a take recorded while watching.
Fed with the engine's events in their order (:meth:`Backlog.apply`), and told when the
scan's own events are all in (:meth:`Backlog.scanned`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dqaf_tui.episode import EpisodeState
from dqaf_tui.events import Assessed, Discovered, Event, StateChanged


@dataclass
class Backlog:
    """The start-up scan's episodes and how far their assessment is (module docstring)."""

    scanning: bool = True
    """The scan's events are still coming: every episode discovered now is backlog."""
    found: set[str] = field(default_factory=set)
    """Found by the scan and not recording."""
    pending: set[str] = field(default_factory=set)
    """Of ``found``, those still to assess (not assessed when found)."""
    assessed: set[str] = field(default_factory=set)
    failed: set[str] = field(default_factory=set)
    refining: set[str] = field(default_factory=set)
    """Of ``found``, those assessed provisionally so far: the models' pass follows."""
    told: bool = False
    """The summary was given."""

    def apply(self, ev: Event) -> None:
        """Follow one engine event."""
        key = ev.episode
        if key is None:
            return
        if isinstance(ev, Discovered):
            if self.scanning:
                self.found.add(key)
                if ev.state != EpisodeState.ASSESSED:
                    self.pending.add(key)
            return
        if key not in self.found:
            return
        if isinstance(ev, Assessed):
            (self.refining.add if ev.provisional else self.refining.discard)(key)
        if isinstance(ev, StateChanged) and ev.state == EpisodeState.RECORDING:
            self.found.discard(key)  # being recorded: a take of this session
            self.pending.discard(key)
        elif key in self.pending and isinstance(ev, Assessed):
            self.pending.discard(key)
            self.assessed.add(key)
        elif (key in self.pending and isinstance(ev, StateChanged)
              and ev.state == EpisodeState.FAILED):
            self.pending.discard(key)
            self.failed.add(key)

    def scanned(self) -> None:
        """The scan's events are all in: what is discovered from now on is new."""
        self.scanning = False

    def opens_by_itself(self, key: str) -> bool:
        """Whether a fresh assessment of ``key`` may open by itself: not for the
        backlog (nor while the scan's events are still coming)."""
        return not self.scanning and key not in self.found

    def announces_itself(self, key: str | None) -> bool:
        """Whether a notice about ``key`` (its failure) is shown on its own: not for the
        backlog, which the summary counts (the queue row says why each failed)."""
        return key is None or key not in self.found

    @property
    def settled(self) -> bool:
        return not self.scanning and not self.pending

    @property
    def failures(self) -> int:
        """Episodes of the backlog that could not be assessed."""
        return len(self.failed & self.found)

    def summary(self) -> str | None:
        """Once, when the backlog is settled: what the scan found, in one line
        (``13 episodes found and assessed``; ``13 episodes found, 2 could not be
        assessed``; with ``; the models' assessments follow`` when the backlog was
        assessed provisionally, ``watch.work_queue``). None before, after, and when
        the scan found nothing."""
        if self.told or not self.settled or not self.found:
            return None
        self.told = True
        n = len(self.found)
        found = f"{n} episode{'s' if n != 1 else ''} found"
        follow = "; the models' assessments follow" if self.refining else ""
        if not self.failures:
            return f"{found} and assessed{follow}"
        return f"{found}, {self.failures} could not be assessed{follow}"
