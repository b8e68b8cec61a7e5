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

Cost: the roots of the rows are read in one query and kept by the Store; an unknown
key then costs one ``lstat``, one fingerprint and one indexed lookup per root.
"""

from __future__ import annotations

import os
import sqlite3
from dataclasses import dataclass
from pathlib import Path

from dqaf_tui.fingerprint import fingerprint

#: Rows sharing one fingerprint beyond which it is no take's own (copies aside).
_MOST = 8


@dataclass(frozen=True)
class Move:
    """The stored episode (row ``id``, key ``old_key``) now at ``path`` under ``key``."""

    id: int
    old_key: str
    key: str
    path: str


def root_of(key: str, path: str) -> str | None:
    """The root of one row (``path`` minus ``/key``), None if ``path`` does not end so."""
    tail = "/" + key
    return path[:-len(tail)] if len(path) > len(tail) and path.endswith(tail) else None


def roots(conn: sqlite3.Connection) -> set[str]:
    """The recordings roots of the stored folder and file episodes."""
    return {root for key, path in conn.execute("SELECT key, path FROM episodes")
            if (root := root_of(str(key), str(path))) is not None}


def _usable(key: str) -> bool:
    return bool(key) and key != "." and not key.startswith("/") \
        and ".." not in key.split("/")


def find_move(conn: sqlite3.Connection, known_roots: set[str], key: str,
              path: Path | str | None = None, fp: str | None = None) -> Move | None:
    """The stored episode the unknown ``key`` is, moved (module docstring), or None.

    ``path``: where the episode of ``key`` is (default: ``R/key`` under each root of
    ``known_roots``); ``fp`` its fingerprint if already computed. Reads only: the
    caller updates the row (in a write transaction, checking that nothing changed)."""
    if not _usable(key):
        return None
    places = [Path(path)] if path is not None else [Path(r) / key for r in sorted(known_roots)]
    for place in places:
        if not os.path.lexists(place):
            continue
        try:
            content = fp if fp is not None and path is not None else fingerprint(place)
        except (OSError, ValueError):
            continue
        same = conn.execute("SELECT id, key, path FROM episodes WHERE fingerprint = ? "
                            "AND key != ? LIMIT ?", (content, key, _MOST + 1)).fetchall()
        if len(same) > _MOST:  # not one take's content (files without their own times)
            continue
        gone = [Move(int(row[0]), row[1], key, str(place.absolute())) for row in same
                if root_of(str(row[1]), str(row[2])) and not os.path.lexists(row[2])]
        if len(gone) == 1:
            return gone[0]
    return None
