"""What keeps a silent or failing model server from costing minutes: deadlines, a breaker.

- :class:`Breaker`, one per model server (shared by every task's stages in a run): after
  ``max_failures`` failed model calls in a row, or at once when a call is still
  unanswered at its episode's deadline (the server is too slow to be of use), the
  server is *open*: every model call is skipped (the stages fall back to the embedded
  ones) for ``cooldown_s``. Then one call may go as a probe (*half-open*): its success
  closes the breaker, its failure opens it again for twice the cool-down (at most
  ``max_cooldown_s``). The count does not restart per episode: it carries over.
- :class:`Deadlines`, one per set of model stages: one deadline per episode across the
  semantic and the feedback stage. :meth:`Deadlines.begin` starts (restarts) the clock,
  :meth:`Deadlines.active` gives the running deadline (starting one when none runs) and
  :meth:`Deadlines.end` closes it (the feedback is the last model call of an assessment),
  so a later assessment of the same episode gets a clock of its own.

Times are ``time.monotonic()``; the wall clock only words the breaker's status.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable

#: Failure kinds that say nothing about the server: the request was never sent (the
#: episode's deadline had passed, the episode has no frames) or it was refused for its
#: content (400). They neither count towards opening the breaker nor close it.
NEUTRAL_KINDS = frozenset({"deadline", "no_frames", "bad_request", "disabled"})


class Breaker:
    """A circuit breaker over one model server (module docstring). Thread-safe."""

    def __init__(self, max_failures: int = 3, cooldown_s: float = 120.0,
                 max_cooldown_s: float = 900.0, *,
                 clock: Callable[[], float] = time.monotonic,
                 wall: Callable[[], float] = time.time) -> None:
        self.max_failures = max(1, int(max_failures))
        self.cooldown_s, self.max_cooldown_s = cooldown_s, max(cooldown_s, max_cooldown_s)
        self._clock, self._wall = clock, wall
        self._lock = threading.Lock()
        self._failures = 0
        self._open_until: float | None = None   # monotonic end of the cool-down
        self._open_wall: float = 0.0            # the same moment on the wall clock
        self._cooldown = cooldown_s
        self._probing = False
        self._why = ""

    def blocked(self) -> str:
        """'' when a model call may be made now; else why it is skipped. After the
        cool-down exactly one caller gets '' (the probe) until it reports back."""
        with self._lock:
            if self._open_until is None:
                return ""
            if self._clock() < self._open_until or self._probing:
                return self._skip_words()
            self._probing = True
            return ""

    def succeeded(self) -> None:
        """A model call answered: the breaker closes, the count restarts."""
        with self._lock:
            self._failures, self._open_until, self._probing = 0, None, False
            self._cooldown, self._why = self.cooldown_s, ""

    def failed(self, kind: str, *, at_deadline: bool = False) -> bool:
        """A model call failed with ``kind`` (``LlmError.kind``); ``at_deadline``: it was
        cut by its episode's deadline. Returns True when this opened the breaker."""
        if kind in NEUTRAL_KINDS and not at_deadline:
            return False
        with self._lock:
            self._failures += 1
            probe, self._probing = self._probing, False
            if at_deadline:
                why = f"no answer within the episode deadline ({kind})"
            elif self._failures >= self.max_failures or probe:
                why = (f"{self._failures} failed model call{'s' if self._failures > 1 else ''}"
                       f" in a row, last: {kind}")
            else:
                return False
            if probe:  # the probe after a cool-down failed: wait twice as long
                self._cooldown = min(self.max_cooldown_s, 2 * self._cooldown)
            was_open = self._open_until is not None and not probe
            self._open_until = self._clock() + self._cooldown
            self._open_wall = self._wall() + self._cooldown
            self._why = why
            return not was_open

    @property
    def is_open(self) -> bool:
        with self._lock:
            return self._open_until is not None

    @property
    def skipping(self) -> bool:
        """Open and within its cool-down: a model call now would be skipped."""
        with self._lock:
            return self._open_until is not None and self._clock() < self._open_until

    def status(self) -> str:
        """The breaker in words for a status line ('' when closed): ``models skipped
        until 14:32:05 (3 failed model calls in a row, last: timeout)``, or ``models:
        retrying (...)`` once the cool-down is over."""
        with self._lock:
            if self._open_until is None:
                return ""
            if self._clock() >= self._open_until:
                return f"models: trying again ({self._why})"
            return self._skip_words()

    def _skip_words(self) -> str:
        until = time.strftime("%H:%M:%S", time.localtime(self._open_wall))
        return f"models skipped until {until} ({self._why})"


class Deadlines:
    """One model deadline per episode, shared by the semantic and feedback stages
    (module docstring). Thread-safe; keeps the latest 256 episodes."""

    def __init__(self, deadline_s: float = 240.0, *,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.deadline_s = deadline_s
        self._clock = clock
        self._lock = threading.Lock()
        self._running: OrderedDict[str, float] = OrderedDict()

    def begin(self, key: str, deadline_s: float | None = None) -> float:
        """Start (restart) ``key``'s clock now; returns its deadline."""
        with self._lock:
            return self._start(key, deadline_s)

    def active(self, key: str) -> float:
        """``key``'s running deadline, started now when none runs."""
        with self._lock:
            hit = self._running.get(key)
            return hit if hit is not None else self._start(key, None)

    def get(self, key: str) -> float | None:
        """``key``'s running deadline, or None (nothing started)."""
        with self._lock:
            return self._running.get(key)

    def end(self, key: str, deadline: float | None = None) -> None:
        """``key``'s assessment is done with models: the next one starts a new clock.
        With ``deadline``, only if that clock still runs (not one begun since)."""
        with self._lock:
            if deadline is None or self._running.get(key) == deadline:
                self._running.pop(key, None)

    def passed(self, key: str) -> bool:
        d = self.get(key)
        return d is not None and self._clock() >= d

    def _start(self, key: str, deadline_s: float | None) -> float:
        d = self._clock() + (deadline_s or self.deadline_s)
        self._running[key] = d
        self._running.move_to_end(key)
        while len(self._running) > 256:
            self._running.popitem(last=False)
        return d
