"""The engine's work: which take is assessed next, by which worker.

Three kinds of job (:class:`Job`), each a take's key:

- ``LIVE``: a take recorded while watching, finished: its assessment is what the
  operator waits for, so it has a worker of its own and is never behind the backlog;
- ``BACKLOG``: a take the start-up scan found finished (or one that changed while not
  being recorded): assessed by the *backlog* worker, at once, with the embedded
  backends when model stages are in use (a provisional assessment: the queue fills in
  seconds, whatever the backlog's size);
- ``MODELS``: the model stages' final assessment of a backlog take, done by the
  backlog worker once every ``BACKLOG`` job is done and only while no take is being
  recorded or finished (``quiet``): the model server's time goes to the operator's
  takes first. A backlog model pass already under way when a take starts is finished.

Jobs of one kind are taken in the order they were put. :meth:`WorkQueue.close` wakes
every waiting worker with ``None``.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from enum import Enum


class Job(Enum):
    LIVE = "live"
    BACKLOG = "backlog"
    MODELS = "models"


class WorkQueue:
    """Jobs for the two workers (module docstring); thread-safe."""

    def __init__(self, quiet: Callable[[], bool], poll_s: float = 0.25) -> None:
        self.quiet, self.poll_s = quiet, poll_s
        self._jobs: dict[Job, deque[str]] = {j: deque() for j in Job}
        self._cond = threading.Condition()
        self._closed = False

    def put(self, key: str, job: Job) -> None:
        with self._cond:
            self._jobs[job].append(key)
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def wake(self) -> None:
        """Look again whether model jobs may start (a take ended)."""
        with self._cond:
            self._cond.notify_all()

    def empty(self) -> bool:
        with self._cond:
            return not any(self._jobs.values())

    def pending(self, job: Job) -> int:
        with self._cond:
            return len(self._jobs[job])

    def get_live(self) -> str | None:
        """The next ``LIVE`` job, waiting for one; None once closed."""
        with self._cond:
            while not self._closed and not self._jobs[Job.LIVE]:
                self._cond.wait()
            return None if self._closed else self._jobs[Job.LIVE].popleft()

    def get_backlog(self) -> tuple[str, Job] | None:
        """The next ``BACKLOG`` job, else the next ``MODELS`` one when ``quiet()``
        (looked at again every ``poll_s`` and at each :meth:`wake`), waiting for one;
        None once closed."""
        with self._cond:
            while not self._closed:
                if self._jobs[Job.BACKLOG]:
                    return self._jobs[Job.BACKLOG].popleft(), Job.BACKLOG
                if self._jobs[Job.MODELS] and self.quiet():
                    return self._jobs[Job.MODELS].popleft(), Job.MODELS
                self._cond.wait(self.poll_s if self._jobs[Job.MODELS] else None)
            return None
