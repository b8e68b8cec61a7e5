"""Finding the stored episode a moved folder used to be.

An episode's key is its path under the recordings root, so renaming a folder (``mv
D/task "D/task renamed"``) gives its episodes new keys. The content fingerprint
(:mod:`dqaf_tui.fingerprint`) does not depend on the location, so the store re-links
instead of starting over: an unknown key ``K`` whose folder ``R/K`` (``R`` a root the
store already knows) has the fingerprint of exactly one stored episode whose own path
no longer exists *is* that episode, moved. Its row takes the new key and path and
keeps its assessments and the decision log (they refer to the row, not to the key):
nothing is assessed again, and decisions stay current.

Only folder and file episodes re-link (a row whose path ends with its key); episodes
of a LeRobot dataset share the dataset's fingerprint and never do. Two gone episodes
with the fingerprint (copies of one take, both moved) are ambiguous: none is chosen.
"""

from __future__ import annotations

import os
import sqlite3
from dataclasses import dataclass
from pathlib import Path

from dqaf_tui.fingerprint import fingerprint

# The roots of the stored rows: a row's path minus "/<key>" where the path ends so.
_ROOTS = """SELECT DISTINCT substr(path, 1, length(path) - length(key) - 1) FROM episodes
            WHERE length(path) > length(key) + 1 AND substr(path, -length(key)) = key
              AND substr(path, -length(key) - 1, 1) = '/'"""


@dataclass(frozen=True)
class Move:
    """The stored episode (row ``id``, key ``old_key``) now at ``path`` under ``key``."""

    id: int
    old_key: str
    key: str
    path: str


def _usable(key: str) -> bool:
    return bool(key) and key != "." and not key.startswith("/") \
        and ".." not in Path(key).parts


def find_move(conn: sqlite3.Connection, key: str, path: Path | str | None = None,
              fp: str | None = None) -> Move | None:
    """The stored episode the unknown ``key`` is, moved (module docstring), or None.

    ``path``: where the episode of ``key`` is (default: ``R/key`` under each known
    root ``R`` that has it); ``fp`` its fingerprint if already computed. Reads only:
    the caller updates the row (in a write transaction, checking nothing changed)."""
    if not _usable(key):
        return None
    if path is not None:
        places = [Path(path)]
    else:
        places = [Path(root) / key for (root,) in conn.execute(_ROOTS) if root]
    for place in places:
        if not os.path.lexists(place):
            continue
        try:
            content = fp if fp is not None and path is not None else fingerprint(place)
        except (OSError, ValueError):
            continue
        gone = [
            Move(int(row[0]), row[1], key, str(place.absolute()))
            for row in conn.execute(
                "SELECT id, key, path FROM episodes WHERE fingerprint = ? AND key != ?",
                (content, key))
            if str(row[2]).endswith("/" + str(row[1])) and not os.path.lexists(row[2])]
        if len(gone) == 1:
            return gone[0]
    return None
