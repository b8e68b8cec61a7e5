"""The backlog's two passes when model stages are in use (``watch.work_queue``).

A take the start-up scan found finished is assessed first with the task's embedded
backends (kinematic progress, template feedback), stored as a *provisional* assessment
whose note says the model stages are still to come (``provisional.provisional_note``,
``queued=True``); its episode, as read then, waits here for the *model pass*, the
ordinary ``assess`` with the session's backends. A take whose recording changed
between the passes gets no model pass here: the next scan finds it again. Without
model stages (or with their server being skipped) there is one pass, the final one.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple

from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.episode import Episode
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.report import Assessment
from dqaf_tui.session import Session
from dqaf_tui.task import Task
from dqaf_tui.watch.provisional import pending_stages, provisional_note


class Waiting(NamedTuple):
    """A backlog take assessed provisionally: the episode read, its folder, and the
    content fingerprint its provisional assessment was stored with."""

    episode: Episode
    path: Path
    fingerprint: str


class BacklogPasses:
    """The first and the model pass of backlog takes (module docstring); ``waiting``:
    key -> the take waiting for its model pass."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.waiting: dict[str, Waiting] = {}

    def first(self, ep: Episode, task: Task, source: str) -> Assessment | None:
        """The provisional assessment of a backlog take, None without model stages."""
        vlm, feedback = pending_stages(self.session.backends_for(task))
        if not (vlm or feedback):
            return None
        embedded = self.session.embedded_backends_for(task)
        return assess(ep, task, dataclasses.replace(embedded, notes=[
            *embedded.notes, provisional_note(vlm, feedback, queued=True)]),
            self.session.context(source))

    def wait(self, key: str, ep: Episode, path: Path, fp: str) -> None:
        """``key``'s provisional assessment is stored: its model pass is to come."""
        self.waiting[key] = Waiting(ep, path, fp)

    def models(self, key: str) -> tuple[Waiting, Task, Assessment] | None:
        """The model pass of ``key`` (no longer waiting afterwards), None when its
        recording changed since the first pass."""
        w = self.waiting.pop(key)
        if fingerprint(w.path) != w.fingerprint:
            return None
        task, source = self.session.task_for(w.path)
        report = assess(w.episode, task, self.session.backends_for(task),
                        self.session.context(source))
        return w, task, report
