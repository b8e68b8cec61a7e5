"""The life of one episode folder as the recorder writes it (``recording-format.md``).

States: ``discovered`` (not looked at yet: the first :meth:`Tracker.tick` decides) ->
``recording`` (``data.json`` or ``colors/`` growing) -> ``complete`` (the
document is terminated: its closing ``}`` was read) or ``aborted`` (unterminated, and
neither ``data.json`` nor ``colors/`` changed for ``quiet_seconds``). An episode found
finished (at start-up, say) goes from ``discovered`` straight to how it ended, never
through ``recording``: the quiet period counts from its files' last write. A pre-v1.3
recording (JPEGs only, then ``data.json`` at once) is ``recording`` until its
``data.json`` is complete; if it never appears within the quiet period the episode
``failed``. Completion is decided by the parser reaching the end of the document, so a
half-written file is never analyzed as if complete.

Frames are read incrementally (``UnitreeLiveReader``): each tick parses only the bytes
appended since the last one, for at most :data:`POLL_BUDGET_S` seconds: a large
``data.json`` found at start-up is read a piece per tick (:attr:`Tracker.behind` is
True until it is caught up, and its state is not decided before), so one big file never
holds up the other episodes. A folder that disappears after the first look (deleted or
moved while recorded) is ``failed``, saying so.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from dqaf_tui.episode import Episode, EpisodeState
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.recorder_activity import last_change_wall
from dqaf_tui.sources.unitree_json import DATA_FILE, UnitreeLiveReader

_UNSEEN = (-2, 0, 0)  # no signature read yet
#: Seconds of parsing per tick (``UnitreeLiveReader.poll``'s budget).
POLL_BUDGET_S = 0.2


def signature(path: Path) -> tuple[int, int, int]:
    """What changes while an episode is written: data.json size and mtime, colors/ mtime."""
    try:
        st = os.stat(path / DATA_FILE)
        size, mtime = st.st_size, st.st_mtime_ns
    except OSError:
        size, mtime = -1, 0
    try:
        cmt = os.stat(path / "colors").st_mtime_ns
    except OSError:
        cmt = 0
    return size, mtime, cmt


@dataclass
class Tracker:
    """Follows one episode folder until it is complete, aborted or failed."""

    key: str
    path: Path
    quiet_seconds: float = 5.0
    robot: str | None = None
    state: EpisodeState = EpisodeState.DISCOVERED  # until the first tick has looked
    reason: str | None = None
    new_frames: int = 0
    _reader: UnitreeLiveReader | None = None
    _sig: tuple[int, int, int] = _UNSEEN
    _changed_at: float = field(default_factory=time.monotonic)

    def __post_init__(self) -> None:
        # An episode found at start-up may have been quiet for long already.
        age = time.time() - last_change_wall(self.path)
        self._changed_at = time.monotonic() - max(0.0, age)

    @property
    def finished(self) -> bool:
        return self.state in (EpisodeState.COMPLETE, EpisodeState.ABORTED, EpisodeState.FAILED)

    @property
    def last_change_age(self) -> float:
        return time.monotonic() - self._changed_at

    def tick(self) -> EpisodeState:
        """Read what was appended and update the state; returns the state."""
        if self.finished:
            return self.state
        if self._sig != _UNSEEN and not self.path.is_dir():
            self.state = EpisodeState.FAILED
            self.reason = "the episode folder was deleted or moved while it was being recorded"
            return self.state
        sig = signature(self.path)
        if sig != self._sig:
            if self._sig != _UNSEEN:  # the first look keeps the age found at start-up
                self._changed_at = time.monotonic()
            self._sig = sig
        self.new_frames = 0
        if sig[0] >= 0:
            try:
                if self._reader is None:
                    self._reader = UnitreeLiveReader(self.path, robot=self.robot)
                self.new_frames = self._reader.poll(budget_s=POLL_BUDGET_S)
            except EpisodeReadError as e:
                self.state, self.reason = EpisodeState.FAILED, str(e)
                return self.state
            if self._reader.terminated:
                self.state = EpisodeState.COMPLETE
                return self.state
            if self._reader.behind:  # more is already written: read on at the next tick
                return self.state
        quiet = self.last_change_age >= self.quiet_seconds
        if quiet and sig[0] < 0:
            self.state = EpisodeState.FAILED
            self.reason = "no data.json appeared: the recorder stopped before writing it"
        elif quiet:
            self.state = EpisodeState.ABORTED
        else:  # unterminated and written to within the quiet period: being recorded
            self.state = EpisodeState.RECORDING
        return self.state

    @property
    def behind(self) -> bool:
        """True while bytes already written to data.json are still to be parsed (the
        last tick spent its :data:`POLL_BUDGET_S`)."""
        return self._reader.behind if self._reader is not None else False

    @property
    def problems(self) -> list[str]:
        """What the incremental parser found wrong in data.json, in words."""
        return list(self._reader.tail.problems) if self._reader is not None else []

    @property
    def n_frames(self) -> int:
        return self._reader.n_frames if self._reader is not None else 0

    def episode(self) -> Episode | None:
        """The episode read so far (status recording/complete), None before any frame."""
        if self._reader is None or self._reader.n_frames == 0:
            return None
        try:
            ep = self._reader.episode()
        except EpisodeReadError:
            return None
        if self.state == EpisodeState.ABORTED:

            ep.status = EpisodeState.ABORTED
            ep.warn(f"data.json is unterminated and quiet for {self.quiet_seconds:g} s: "
                    f"{ep.n_frames} complete frames read (recorder stopped)")
        return ep
