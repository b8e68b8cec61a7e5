"""Finding episode folders in a recordings tree and naming them.

An episode folder is one holding ``data.json`` (any recorder version; a ``data.json``
that is a folder too, so that its tracker fails saying so instead of it being skipped
in silence), or an
``episode_*`` folder holding only ``colors/`` (a pre-v1.3 recorder writes JPEGs while
recording and ``data.json`` at the end). Hidden folders (``.dqaf`` state, editor
files) are skipped, symbolic links are not followed (no loops), and an episode's own
sub-folders are not searched further. A folder whose name is not valid UTF-8 (bytes the
store, the reports and the terminal cannot hold) is skipped and said once, by name
with its bad bytes escaped (:func:`undecodable`): the others are watched as usual.

The key of an episode is its path relative to the recordings root, POSIX style
(``pick cube/episode_0003``): unique in the tree and stable across restarts.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from dqaf_tui.events import Notice

DATA_FILE = "data.json"
EPISODE_SUBDIRS = ("colors", "depths", "audios")

logger = logging.getLogger(__name__)
_told: set[str] = set()  # skipped folders already logged by this process


def undecodable(name: str) -> bool:
    """True for a file name holding bytes that are not UTF-8 (Python decodes them to
    lone surrogates, which no UTF-8 text can hold)."""
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def skip_message(parent: Path | str, name: str) -> str:
    """What is said of a skipped folder: its name's repr shows the bad bytes escaped
    (``'ep\\udcff'``)."""
    where = os.fsencode(parent).decode("utf-8", "backslashreplace")
    return (f"{where}: folder name {name!r} is not valid UTF-8: skipped (rename it to "
            "assess it)")


def _log_once(message: str) -> None:
    if message not in _told:
        _told.add(message)
        logger.warning("%s", message)


def is_episode_dir(path: Path) -> bool:
    """True for a folder with ``data.json`` (a file, or anything else by that name), or
    an ``episode_*`` folder with ``colors/``."""
    if os.path.lexists(path / DATA_FILE):
        return True
    return path.name.startswith("episode_") and (path / "colors").is_dir()


def scan(root: Path, on_skip: Callable[[str], None] | None = None) -> Iterator[Path]:
    """Every episode folder under ``root`` (``root`` itself included), sorted by path.

    A folder whose name is not UTF-8 is not searched: ``on_skip`` gets the message
    saying so (:func:`skip_message`) at every scan, so that the caller says it once;
    without ``on_skip`` it is logged once per process."""
    if is_episode_dir(root):
        yield root
        return
    skipped = on_skip or _log_once
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        if (DATA_FILE in filenames or DATA_FILE in dirnames
                or (d.name.startswith("episode_") and "colors" in dirnames)):
            if d != root:
                yield d
            dirnames[:] = []
            continue
        for name in dirnames:
            if undecodable(name) and not name.startswith("."):
                skipped(skip_message(d, name))
        dirnames[:] = sorted(n for n in dirnames
                             if not n.startswith(".") and not undecodable(n))


def episode_dir_of(root: Path, changed: Path) -> Path | None:
    """The episode folder a changed path belongs to, if any: the nearest folder at or
    above it (up to ``root``) that is an episode folder (``.../episode_X/colors/f.jpg``
    -> ``.../episode_X``). Paths inside hidden folders, or below a name that is not
    UTF-8 (see :func:`scan`), belong to none."""
    try:
        rel = changed.relative_to(root)
    except ValueError:
        return None
    if any(part.startswith(".") or undecodable(part) for part in rel.parts):
        return None
    p = changed
    while True:
        if p.name not in EPISODE_SUBDIRS and p.is_dir() and is_episode_dir(p):
            return p
        if p == root or p == p.parent:
            return None
        p = p.parent


#: How far :func:`nothing_to_watch` looks for what ``watch`` does not follow.
_LOOK_DEPTH, _LOOK_ENTRIES = 4, 20_000


def nothing_to_watch(root: Path) -> Notice:
    """What to tell the operator when the start-up scan found no episode folder (a
    ``warning`` when ``root`` holds recordings ``watch`` does not follow).

    No recordings yet, and where ``root`` holds recordings of another kind (a LeRobot
    dataset root, ``meta/info.json``; ``.mcap`` files: within ``_LOOK_DEPTH`` levels,
    hidden folders skipped, links not followed, at most ``_LOOK_ENTRIES`` entries
    looked at), that ``watch`` follows the recorder's episode folders only and which
    command assesses those."""
    datasets: list[str] = []
    mcaps = 0
    seen = 0
    base = len(root.parts)
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        d = Path(dirpath)
        seen += len(dirnames) + len(filenames)
        if "meta" in dirnames and os.path.isfile(d / "meta" / "info.json"):
            datasets.append(d.relative_to(root).as_posix() if d != root else ".")
            dirnames[:] = []
            continue
        mcaps += sum(1 for f in filenames if f.endswith(".mcap"))
        if len(d.parts) - base >= _LOOK_DEPTH or seen > _LOOK_ENTRIES:
            dirnames[:] = []
        else:
            dirnames[:] = sorted(n for n in dirnames if not n.startswith("."))
    where = os.fsencode(root).decode("utf-8", "backslashreplace")
    if not datasets and not mcaps:
        return Notice(None, message=f"no recordings in {where} yet: each take appears "
                      "here as it is recorded (an episode folder with data.json, at any "
                      "depth)")

    def follows(what: str) -> str:
        return ("watch follows takes as they are recorded (episode folders with "
                f"data.json); assess {what} with `dqaf-tui analyze {where}`")

    if datasets == ["."]:
        return Notice(None, message=f"{where} is a LeRobot dataset, not a recorder's "
                      f"folder: {follows('it')}", severity="warning")
    held = []
    if datasets:
        names = ", ".join(datasets[:3]) + (", ..." if len(datasets) > 3 else "")
        held.append(f"{len(datasets)} LeRobot dataset{'s' if len(datasets) > 1 else ''} "
                    f"({names})")
    if mcaps:
        held.append(f"{mcaps} MCAP file{'s' if mcaps > 1 else ''}")
    return Notice(None, message=f"{where} holds no recorder episode folders but "
                  f"{' and '.join(held)}: {follows('them')}", severity="warning")

