"""When the recorder last wrote an episode folder: what tells a take still being
recorded from one whose recorder stopped (the watcher's quiet period, ``collect``
leaving a take alone while it grows, ``analyze`` calling an unterminated file
``recording`` rather than ``aborted`` while it is written)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from dqaf_tui.sources.data_file import DATA_FILE

#: An unterminated data.json written this recently (seconds) is still being recorded:
#: the recorder writes a frame every 1/30 s, and the watcher calls a take quiet this
#: long aborted (its default ``--quiet-seconds``).
RECENT_WRITE_S = 5.0


def last_change_wall(path: Path) -> float:
    """Wall-clock time of the latest write to an episode folder's data.json or colors/
    (0 when neither is there): how long ago the recorder last wrote."""
    times = []
    for p in (path / DATA_FILE, path / "colors"):
        try:
            times.append(os.stat(p).st_mtime)
        except OSError:
            continue
    return max(times, default=0.0)


def still_written(path: Path, within_s: float = RECENT_WRITE_S) -> bool:
    """The recorder wrote the episode folder ``path`` in the last ``within_s`` seconds."""
    return time.time() - last_change_wall(path) < within_s
