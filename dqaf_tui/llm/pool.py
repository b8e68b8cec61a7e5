"""Bounded concurrency for independent calls (semantic updates)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

A = TypeVar("A")
R = TypeVar("R")


def run_bounded(fn: Callable[[A], R], items: Sequence[A], concurrency: int) -> list[R]:
    """``[fn(x) for x in items]`` in input order, at most ``concurrency`` at once.

    With ``concurrency <= 1`` (or one item) it runs inline, in order. The first
    exception is raised after the calls already started have finished; calls not yet
    started are cancelled."""
    if concurrency <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    with ThreadPoolExecutor(max_workers=concurrency, thread_name_prefix="dqaf-llm") as pool:
        futures = [pool.submit(fn, x) for x in items]
        try:
            return [f.result() for f in futures]
        except BaseException:
            for f in futures:
                f.cancel()
            raise
