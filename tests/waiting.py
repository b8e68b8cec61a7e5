"""Waiting in tests for something another thread or process does."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any


def wait_for(pred: Callable[[], bool], timeout: float = 30.0) -> bool:
    """Poll ``pred`` every 50 ms until it holds or ``timeout`` seconds pass; its last
    value (so a caller can ``assert wait_for(...)``)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


class Events:
    """The events an engine emits from its threads, kept in order (its ``on_event``)."""

    def __init__(self) -> None:
        self.items: list[Any] = []
        self.lock = threading.Lock()

    def __call__(self, e: Any) -> None:
        with self.lock:
            self.items.append(e)

    def of(self, kind: type, key: str | None = None) -> list[Any]:
        """The events of ``kind`` (of episode ``key`` when given), in order."""
        with self.lock:
            return [e for e in self.items if isinstance(e, kind)
                    and (key is None or e.episode == key)]
