"""Finding episode folders in a recordings tree and naming them.

An episode folder is one holding ``data.json`` (any recorder version; a ``data.json``
that is a folder too, so that its tracker fails saying so instead of it being skipped
in silence), or an
``episode_*`` folder holding only ``colors/`` (a pre-v1.3 recorder writes JPEGs while
recording and ``data.json`` at the end). Hidden folders (``.dqaf`` state, editor
files) are skipped, symbolic links are not followed (no loops), and an episode's own
sub-folders are not searched further.

The key of an episode is its path relative to the recordings root, POSIX style
(``pick cube/episode_0003``): unique in the tree and stable across restarts.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

DATA_FILE = "data.json"
EPISODE_SUBDIRS = ("colors", "depths", "audios")


def is_episode_dir(path: Path) -> bool:
    """True for a folder with ``data.json`` (a file, or anything else by that name), or
    an ``episode_*`` folder with ``colors/``."""
    if os.path.lexists(path / DATA_FILE):
        return True
    return path.name.startswith("episode_") and (path / "colors").is_dir()


def scan(root: Path) -> Iterator[Path]:
    """Every episode folder under ``root`` (``root`` itself included), sorted by path."""
    if is_episode_dir(root):
        yield root
        return
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        if (DATA_FILE in filenames or DATA_FILE in dirnames
                or (d.name.startswith("episode_") and "colors" in dirnames)):
            if d != root:
                yield d
            dirnames[:] = []
            continue
        dirnames[:] = sorted(n for n in dirnames if not n.startswith("."))


def episode_dir_of(root: Path, changed: Path) -> Path | None:
    """The episode folder a changed path belongs to, if any: the nearest folder at or
    above it (up to ``root``) that is an episode folder (``.../episode_X/colors/f.jpg``
    -> ``.../episode_X``). Paths inside hidden folders belong to none."""
    try:
        rel = changed.relative_to(root)
    except ValueError:
        return None
    if any(part.startswith(".") for part in rel.parts):
        return None
    p = changed
    while True:
        if p.name not in EPISODE_SUBDIRS and p.is_dir() and is_episode_dir(p):
            return p
        if p == root or p == p.parent:
            return None
        p = p.parent
