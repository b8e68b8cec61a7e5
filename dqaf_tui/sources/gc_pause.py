"""Bulk decoding without the cyclic garbage collector.

Parsing a recording allocates tens of thousands of containers (a 15 s xr_teleoperate
``data.json`` is ~30 000 dicts and lists). None of them form reference cycles, and all
are freed by reference counting as soon as the arrays are built, but their allocation
alone triggers repeated collections that each traverse every live object of the
process: on a 1.15 MB file this doubled the parse time (orjson 3.7 ms without, 8.2 ms
with). :func:`paused_gc` suspends automatic collection for such a block. It only
delays collection (nothing is leaked: the block's garbage has no cycles) and restores
the previous state, so nesting and other threads are unaffected beyond the delay.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def paused_gc() -> Iterator[None]:
    """Automatic garbage collection off inside the block, as it was after it."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
