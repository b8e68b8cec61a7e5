"""Waiting in tests for something another thread or process does."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(pred: Callable[[], bool], timeout: float = 30.0) -> bool:
    """Poll ``pred`` every 50 ms until it holds or ``timeout`` seconds pass; its last
    value (so a caller can ``assert wait_for(...)``)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()
