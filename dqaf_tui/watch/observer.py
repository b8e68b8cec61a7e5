"""File-system notifications for the recordings tree, with a polling fallback.

The handler does nothing but hand each changed path to a callback (which marks its
episode dirty): bursts of events coalesce in the engine's dirty set. inotify is used
where available; when it cannot start (no inotify, watch limit exhausted) or when
asked, watchdog's polling observer takes over.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path

from watchdog.events import FileSystemEvent, FileSystemEventHandler
from watchdog.observers.api import BaseObserver

logger = logging.getLogger(__name__)


class _Handler(FileSystemEventHandler):
    def __init__(self, callback: Callable[[Path], None]) -> None:
        self.callback = callback

    def on_any_event(self, event: FileSystemEvent) -> None:
        if event.event_type in ("opened", "closed_no_write"):
            return
        for p in (event.src_path, getattr(event, "dest_path", "")):
            if p:
                self.callback(Path(os.fsdecode(p)))  # bytes not UTF-8 kept as surrogates


def start_observer(root: Path, callback: Callable[[Path], None], use_polling: bool = False,
                   poll_seconds: float = 0.5) -> tuple[BaseObserver, str]:
    """Start watching ``root`` recursively; returns the observer and its kind."""
    from watchdog.observers.polling import PollingObserver

    handler = _Handler(callback)
    if not use_polling:
        from watchdog.observers import Observer

        obs = Observer()
        try:
            obs.schedule(handler, str(root), recursive=True)
            obs.start()
            return obs, "inotify"
        except OSError as e:  # inotify unavailable or its watch limit exhausted: poll instead
            logger.warning("inotify cannot watch %s (%s): polling instead", root, e)
    obs = PollingObserver(timeout=poll_seconds)
    obs.schedule(handler, str(root), recursive=True)
    obs.start()
    return obs, "polling"
