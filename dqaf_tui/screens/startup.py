"""Starting the engine for the app, off the UI thread: the task, the engine, the rows
already in its store, today's decision counts and who decided last."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import date
from pathlib import Path

from dqaf_tui.errors import DqafError
from dqaf_tui.events import Event
from dqaf_tui.session import Session
from dqaf_tui.store import Store
from dqaf_tui.watch.engine_api import EngineFactory, StationEngine
from dqaf_tui.watch.queue_model import QueueRow, load_rows

logger = logging.getLogger(__name__)


@dataclass
class Started:
    engine: StationEngine
    rows: dict[str, QueueRow]
    task: str
    plan: list[str]
    counts: dict[str, int]
    problems: list[str] = field(default_factory=list)
    operator: str | None = None
    """The operator ``counts`` are of."""
    last_operator: str | None = None
    """The operator of the store's latest decision (``Store.last_operator``)."""


def task_summary(session: Session, root: Path) -> tuple[str, list[str]]:
    """(name, plan) of the task the session resolves for ``root`` ("task per folder"
    when neither ``--task`` nor a task file above the recordings names one)."""
    from dqaf_tui.task import find_task_file

    if session.task_file is None and find_task_file(root) is None:
        return "task per folder", []
    task, _source = session.task_for(root)
    return task.name, list(task.plan)


def decision_counts(store: Store, operator: str | None) -> dict[str, int]:
    """Today's accepted and redo counts of ``operator``, for the status bar."""
    counts = store.decision_counts(date.today(), operator=operator)
    return {"accepted": counts.get("accepted", 0), "redo": counts.get("redo", 0)}


def open_engine(factory: EngineFactory | None, root: Path, session: Session,
                state_dir: Path | None, on_event: Callable[[Event], None],
                operator: str | None) -> Started:
    """Build the engine (not started yet) and read what the UI shows first. A bad task
    file is a problem to report, not a reason to stop watching; an engine that cannot
    be built raises."""
    problems = []
    try:
        task, plan = task_summary(session, root)
    except Exception as exc:  # the task file's own message says what is wrong
        logger.warning("task of %s: %s", root, exc, exc_info=not isinstance(exc, DqafError))
        task, plan = "task?", []
        problems.append(str(exc))
    if factory is None:
        from dqaf_tui.watch.engine import Engine

        factory = Engine
    engine = factory(root, session, state_dir=state_dir, on_event=on_event)
    return Started(engine, load_rows(engine.store), task, plan,
                   decision_counts(engine.store, operator), problems, operator,
                   engine.store.last_operator())
