"""What the operator's app needs of a watch engine, as Protocols.

The app drives :class:`~dqaf_tui.watch.engine.Engine` through these and nothing else,
so a test can hand it another engine over a real store (``tests/tui_fakes.py``) and the
type checker holds both to the same contract:

- an :class:`EngineFactory` builds a :class:`StationEngine` (not started yet) for a
  recordings folder and the command's :class:`~dqaf_tui.session.Session`, raising
  when it cannot (no folder, a store it cannot open);
- a :class:`StationEngine` starts and stops its threads, holds the store the app reads,
  describes its backends in one line, and appends the operator's decisions.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from dqaf_tui.events import Event
from dqaf_tui.session import Session
from dqaf_tui.store import Store


class StationEngine(Protocol):
    """A watch engine as the app sees it (see module docstring)."""

    store: Store
    backends_status: str

    def start(self) -> None:
        """Start watching (returns at once; events arrive through ``on_event``)."""
        ...

    def stop(self) -> None:
        """Stop watching and close the store."""
        ...

    def decide(self, key: str, action: str, operator: str, reason: str | None = None,
               feedback_shown: bool = False, assessment_id: int | None = None) -> int:
        """Append the operator's decision on ``key``: on ``assessment_id`` (the one on
        screen), else on its latest assessment. Returns the decision's row id."""
        ...


class EngineFactory(Protocol):
    """Builds the engine of a folder of recordings (``Engine`` itself is one)."""

    def __call__(self, root: Path, session: Session, *, state_dir: Path | None,
                 on_event: Callable[[Event], None]) -> StationEngine:
        ...
