"""Which episodes a path holds, in which format: the entry point of every reader.

``discover(path)`` accepts (``interfaces.md``):

- one xr_teleoperate episode folder (it holds ``data.json``), or that ``data.json``;
  a ``data.json`` that is not a readable file (a folder, a broken link) still makes
  the folder an episode, whose ``load()`` raises an error naming it;
- a LeRobot dataset root (``meta/info.json``): every episode in it;
- an ``.mcap`` file;
- any other folder: searched at any depth for the three above, in natural order
  (``episode_2`` before ``episode_10``), skipping hidden entries (``.dqaf``, ``.git``)
  and following symbolic links without looping. An episode folder or dataset root is
  not searched further.

Nothing is read beyond what finding the episodes needs (LeRobot metadata); each
:class:`EpisodeHandle` reads its episode on ``load()``. Heavy libraries (pyarrow, PyAV,
mcap) are imported by the readers when an episode is read, not here.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.errors import DqafError, EpisodeReadError

if TYPE_CHECKING:
    from dqaf_tui.task import McapTopics

DATA_FILE = "data.json"
INFO_FILE = os.path.join("meta", "info.json")
MCAP_SUFFIX = ".mcap"


class NoEpisodesFound(DqafError):
    """The path holds nothing that looks like an episode; the message says what was
    looked for."""

    def __init__(self, path: Path, reason: str | None = None) -> None:
        self.path = path
        super().__init__(reason or (
            f"no data.json episode folders, no LeRobot dataset (meta/info.json), no .mcap "
            f"files under {path}"))


@dataclass(frozen=True)
class EpisodeHandle:
    """One episode found by :func:`discover`; ``load()`` reads it.

    ``load()`` returns an :class:`Episode` or raises :class:`EpisodeReadError` (never
    another exception for bad input). ``index``: the ``episode_index`` of an episode of
    a LeRobot dataset (``path`` is the dataset root), else None.
    """

    id: str
    path: Path
    format: SourceFormat
    _loader: Callable[[], Episode] = field(repr=False, compare=False)
    index: int | None = None

    def load(self) -> Episode:
        try:
            return self._loader()
        except EpisodeReadError:
            raise
        except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
            raise EpisodeReadError(self.path, f"cannot be read ({type(e).__name__}: {e})") \
                from None


def natural_key(name: str) -> list[int | str]:
    """Sort key that orders digit runs by value: ``ep2`` < ``ep10``."""
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name)]


def _unitree(folder: Path, robot_hint: str | None) -> EpisodeHandle:
    def load() -> Episode:
        from dqaf_tui.sources.unitree_json import read_unitree_episode

        return read_unitree_episode(folder, robot=robot_hint)

    return EpisodeHandle(folder.name, folder, SourceFormat.UNITREE_JSON, load)


def _mcap(file: Path, robot_hint: str | None, topics: McapTopics | None) -> EpisodeHandle:
    def load() -> Episode:
        from dqaf_tui.sources.mcap_source import read_mcap_episode

        return read_mcap_episode(file, robot_hint=robot_hint, topics=topics)

    return EpisodeHandle(file.stem, file, SourceFormat.MCAP, load)


def _lerobot(root: Path, robot_hint: str | None) -> list[EpisodeHandle]:
    """One handle per episode; a dataset whose metadata is unreadable gives one handle
    whose ``load()`` raises that error (the rest of a search goes on)."""
    from dqaf_tui.sources.lerobot import LeRobotDataset

    try:
        ds = LeRobotDataset(root, robot_hint=robot_hint)
    except EpisodeReadError as e:
        err = e

        def fail() -> Episode:
            raise err

        return [EpisodeHandle(root.name, root, SourceFormat.LEROBOT, fail)]
    return [EpisodeHandle(h.id, root, SourceFormat.LEROBOT, h.load, h.index) for h in ds]


def _is_dataset(path: Path) -> bool:
    return os.path.isfile(os.path.join(path, INFO_FILE))


def _is_episode(path: Path) -> bool:
    """A folder holding ``data.json``, whatever it is: a ``data.json`` that is a folder
    makes an episode whose ``load()`` says so, not a folder searched further."""
    return os.path.lexists(os.path.join(path, DATA_FILE))


def discover(path: Path | str, robot_hint: str | None = None,
             mcap_topics: McapTopics | None = None) -> list[EpisodeHandle]:
    """The episodes under ``path`` (see the module docstring), in a stable order.

    ``robot_hint`` (a profile name from the task file) and ``mcap_topics`` are passed
    to the readers. Raises :class:`NoEpisodesFound` when nothing matches.
    """
    path = Path(path)
    if not path.exists():
        raise NoEpisodesFound(path, f"{path}: no such file or folder")
    if path.is_file():
        if path.suffix.lower() == MCAP_SUFFIX:
            return [_mcap(path, robot_hint, mcap_topics)]
        if path.name == DATA_FILE:
            return [_unitree(path.parent, robot_hint)]
        raise NoEpisodesFound(path, f"{path}: not an episode (expected an .mcap file, a "
                                    "data.json, an episode folder or a LeRobot dataset)")
    found: list[EpisodeHandle] = []
    _walk(path, robot_hint, mcap_topics, found, set())
    if not found:
        raise NoEpisodesFound(path)
    return found


def _walk(folder: Path, robot_hint: str | None, topics: McapTopics | None,
          found: list[EpisodeHandle], seen: set[tuple[int, int]]) -> None:
    try:
        st = folder.stat()
    except OSError:
        return
    key = (st.st_dev, st.st_ino)
    if key in seen:  # a symbolic link back up the tree, or a second link to one folder
        return
    seen.add(key)
    if _is_episode(folder):
        found.append(_unitree(folder, robot_hint))
        return
    if _is_dataset(folder):
        found.extend(_lerobot(folder, robot_hint))
        return
    try:
        with os.scandir(folder) as it:
            entries = sorted((e for e in it if not e.name.startswith(".")),
                             key=lambda e: natural_key(e.name))
    except OSError:
        return
    for entry in entries:
        try:
            is_dir = entry.is_dir()  # follows symbolic links
            is_file = not is_dir and entry.is_file()
        except OSError:
            continue
        if is_file and entry.name.lower().endswith(MCAP_SUFFIX):
            found.append(_mcap(Path(entry.path), robot_hint, topics))
        elif is_dir:
            _walk(Path(entry.path), robot_hint, topics, found, seen)


def discover_one(ref: Path | str, robot_hint: str | None = None) -> EpisodeHandle:
    """The one episode a reference names: a path (its first episode), or
    ``<dataset>#<episode id>`` for one episode of a LeRobot dataset (as ``calibrate``
    writes expert and reference ids). Raises what :func:`discover` raises, or
    :class:`EpisodeReadError` when the named episode is not there."""
    path = Path(ref)
    base, sep, ident = str(path).rpartition("#")
    if sep and not path.exists() and Path(base).exists():
        for h in discover(Path(base), robot_hint=robot_hint):
            if h.id == ident:
                return h
        raise EpisodeReadError(Path(base), f"has no episode {ident!r}")
    handles = discover(path, robot_hint=robot_hint)
    if not handles:
        raise EpisodeReadError(path, "holds no episode")
    return handles[0]
