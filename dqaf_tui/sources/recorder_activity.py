"""When the recorder last wrote an episode folder: what tells a take still being
recorded from one whose recorder stopped (the watcher's quiet period, ``collect``
leaving a take alone while it grows)."""

from __future__ import annotations

import os
from pathlib import Path

from dqaf_tui.sources.unitree_json import DATA_FILE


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
