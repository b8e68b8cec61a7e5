"""The watch engine's writes to its store, made to survive a store that fails them.

``database or disk is full`` or a lock held too long must never stop the engine's
threads (module docstring of :mod:`dqaf_tui.watch.engine`):

- :meth:`StoreWrites.best_effort` (state changes): one try; a failure is reported and
  the write dropped. An episode the store does not hold yet (its first write failed)
  is no failure: its row is written with its assessment.
- :meth:`StoreWrites.retrying` (assessments): retried while it fails with an
  ``OperationalError``, waiting 0.5 s doubling to 10 s, for up to ``retry_seconds``;
  None when it never succeeded (given up, or the engine is stopping).

An outage is one ``EngineError`` when it starts, then one every
:data:`STORE_ERROR_EVERY_S` while it lasts; its start and end are logged.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from collections.abc import Callable
from typing import TypeVar

from dqaf_tui.events import EngineError, Event
from dqaf_tui.store import Store, StoreError, UnknownEpisode

logger = logging.getLogger(__name__)
T = TypeVar("T")

#: Seconds between two EngineErrors about the same store outage.
STORE_ERROR_EVERY_S = 30.0


class StoreWrites:
    """Writes to ``store`` that report failures through ``emit`` (module docstring);
    ``stop`` set: failures while stopping are not reported, retries end."""

    def __init__(self, store: Store, emit: Callable[[Event], None], stop: threading.Event,
                 retry_seconds: float) -> None:
        self.store, self.emit, self.stop = store, emit, stop
        self.retry_seconds = retry_seconds
        self._failing_since: float | None = None
        self._reported_at = 0.0

    def best_effort(self, what: str, fn: Callable[[], T]) -> T | None:
        """``fn()`` (a store write); on a store failure, report it and return None."""
        try:
            out = fn()
        except UnknownEpisode:
            return None
        except (sqlite3.OperationalError, StoreError) as e:
            if not self.stop.is_set():
                self._failed(what, e)
            return None
        self._ok()
        return out

    def retrying(self, what: str, fn: Callable[[], T]) -> T | None:
        """``fn()`` (a store write) retried with backoff (module docstring)."""
        delay, give_up = 0.5, time.monotonic() + self.retry_seconds
        while True:
            try:
                out = fn()
            except sqlite3.OperationalError as e:
                if self.stop.is_set():
                    return None
                self._failed(what, e, retry_s=delay)
                if time.monotonic() + delay > give_up:
                    return None
                self.stop.wait(delay)
                delay = min(10.0, 2 * delay)
                continue
            self._ok()
            return out

    def _failed(self, what: str, e: Exception, retry_s: float | None = None) -> None:
        now = time.monotonic()
        first = self._failing_since is None
        if first:
            self._failing_since = now
            logger.error("state database %s: %s failed: %s", self.store.path, what, e)
        if first or now - self._reported_at >= STORE_ERROR_EVERY_S:
            self._reported_at = now
            then = f"; retrying in {retry_s:g} s" if retry_s is not None else ""
            self.emit(EngineError(None, message=f"state database {self.store.path}: {what} "
                                  f"failed ({e}){then}: free space in "
                                  f"{self.store.path.parent}"))

    def _ok(self) -> None:
        if self._failing_since is not None:
            logger.info("state database %s is written again (after %.0f s)", self.store.path,
                        time.monotonic() - self._failing_since)
            self._failing_since = None
