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

Confinement: by default a symbolic link is followed only where it stays inside the
folder given (its real path under the given path's real path); one leading out (a
folder, an ``.mcap`` file, an episode's ``data.json`` or ``colors/``) is not read and
becomes an episode whose ``load()`` says so (``follow_links=True``, the commands'
``--follow-links``, follows them all). Errors never quote a file's content.

Names: a folder or ``.mcap`` file whose name is not valid UTF-8 (bytes that the
reports, the store and the terminal cannot hold) is not read either, if it holds
episodes: it becomes one episode whose ``load()`` names it, its bad bytes escaped
(``'ep\\udcff'``), with a printable id and path; the other episodes are read as usual.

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
from typing import TYPE_CHECKING, TypeVar

from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.errors import DqafError, EpisodeReadError

if TYPE_CHECKING:
    from concurrent.futures import Executor

    from dqaf_tui.task import McapTopics

T = TypeVar("T")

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
    a LeRobot dataset (``path`` is the dataset root), else None. ``refused``: set when
    discovery already knows the episode is not to be read (a name that is not UTF-8, a
    link out of the folder given): ``load()`` raises it, and ``path`` (printable) may
    not exist as such, so a caller should not look at the files before loading.
    """

    id: str
    path: Path
    format: SourceFormat
    _loader: Callable[[], Episode] = field(repr=False, compare=False)
    index: int | None = None
    refused: EpisodeReadError | None = field(default=None, compare=False)
    _soon: Callable[[Executor], Callable[[], Episode]] | None = field(
        default=None, repr=False, compare=False)

    def load(self) -> Episode:
        return self._guarded(self._loader)

    def load_soon(self, checks: Executor) -> Callable[[], Episode]:
        """``load()`` in two steps: what can be read now is, and the callable returned
        gives the Episode (or raises what ``load()`` raises), after the work handed to
        ``checks`` meanwhile (a LeRobot episode: its videos' first-frame decodes,
        ``LeRobotDataset.read_soon``). A format without such work is loaded now."""
        soon = self._soon
        if soon is None:
            episode = self.load()
            return lambda: episode
        finish = self._guarded(lambda: soon(checks))
        return lambda: self._guarded(finish)

    def _guarded(self, step: Callable[[], T]) -> T:
        try:
            return step()
        except EpisodeReadError:
            raise
        except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
            raise EpisodeReadError(self.path, f"cannot be read ({type(e).__name__}: {e})") \
                from None


def natural_key(name: str) -> list[int | str]:
    """Sort key that orders digit runs by value: ``ep2`` < ``ep10``."""
    return [int(p) if p.isdigit() else p.lower() for p in re.split(r"(\d+)", name)]


def printable(path: Path | str) -> str:
    """``path`` as text any UTF-8 output can hold: bytes that are not UTF-8 appear
    escaped as in a repr (``ep\\udcff``); a valid path is unchanged."""
    return str(path).encode("utf-8", "backslashreplace").decode("utf-8")


def _undecodable(name: str) -> bool:
    try:
        name.encode("utf-8")
    except UnicodeEncodeError:
        return True
    return False


def _refused(path: Path, fmt: SourceFormat, reason: str) -> EpisodeHandle:
    """A handle in place of what cannot be read (a name that is not UTF-8, a link out
    of the folder given): printable id and path; ``load()`` raises ``reason``."""
    shown = Path(printable(path))
    err = EpisodeReadError(shown, reason)

    def fail() -> Episode:
        raise err

    return EpisodeHandle(shown.name or str(shown), shown, fmt, fail, refused=err)


def _inside(path: Path | str, confine: Path | None) -> bool:
    """``path``'s real location is under ``confine`` (always, without confinement)."""
    if confine is None:
        return True
    real = os.path.realpath(path)
    return real == str(confine) or real.startswith(str(confine).rstrip(os.sep) + os.sep)


def _link_out(path: Path, confine: Path) -> str:
    return (f"is a symbolic link out of {printable(confine)} (to "
            f"{printable(os.path.realpath(path))}): not followed (--follow-links follows it)")


def _unitree(folder: Path, robot_hint: str | None,
             confine: Path | None = None) -> EpisodeHandle:
    def load() -> Episode:
        from dqaf_tui.sources.unitree_json import read_unitree_episode

        for part in (DATA_FILE, "colors"):
            inner = folder / part
            if confine is not None and os.path.lexists(inner) and not _inside(inner, confine):
                raise EpisodeReadError(inner, _link_out(inner, confine))
        return read_unitree_episode(folder, robot=robot_hint, unterminated=None)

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
    return [EpisodeHandle(h.id, root, SourceFormat.LEROBOT, h.load, h.index,
                          _soon=h.load_soon) for h in ds]


def _is_dataset(path: Path) -> bool:
    return os.path.isfile(os.path.join(path, INFO_FILE))


def _is_episode(path: Path) -> bool:
    """A folder holding ``data.json``, whatever it is: a ``data.json`` that is a folder
    makes an episode whose ``load()`` says so, not a folder searched further."""
    return os.path.lexists(os.path.join(path, DATA_FILE))


def discover(path: Path | str, robot_hint: str | None = None,
             mcap_topics: McapTopics | None = None,
             follow_links: bool = False) -> list[EpisodeHandle]:
    """The episodes under ``path`` (see the module docstring), in a stable order.

    ``robot_hint`` (a profile name from the task file) and ``mcap_topics`` are passed
    to the readers; ``follow_links`` follows symbolic links out of ``path`` too.
    Raises :class:`NoEpisodesFound` when nothing matches.
    """
    path = Path(path)
    if _undecodable(str(path)):
        raise NoEpisodesFound(Path(printable(path)), f"{printable(path)}: the path is not "
                              "valid UTF-8: not read (rename it)")
    if not path.exists():
        raise NoEpisodesFound(path, f"{path}: no such file or folder")
    if path.is_file():
        if path.suffix.lower() == MCAP_SUFFIX:
            return [_mcap(path, robot_hint, mcap_topics)]
        if path.name == DATA_FILE:
            folder = path.parent
            return [_unitree(folder, robot_hint,
                             None if follow_links else Path(os.path.realpath(folder)))]
        raise NoEpisodesFound(path, f"{path}: not an episode (expected an .mcap file, a "
                                    "data.json, an episode folder or a LeRobot dataset)")
    found: list[EpisodeHandle] = []
    walk = _Walk(robot_hint, mcap_topics,
                 None if follow_links else Path(os.path.realpath(path)))
    walk.folder(path, found)
    if not found:
        raise NoEpisodesFound(path)
    return found


@dataclass
class _Walk:
    """One search of a folder tree (module docstring); ``confine``: the real path links
    may not leave (None: follow every link)."""

    robot_hint: str | None
    topics: McapTopics | None
    confine: Path | None
    seen: set[tuple[int, int]] = field(default_factory=set)

    def folder(self, folder: Path, found: list[EpisodeHandle]) -> None:
        try:
            st = folder.stat()
        except OSError:
            return
        key = (st.st_dev, st.st_ino)
        if key in self.seen:  # a symbolic link back up the tree, or a second link to one
            return
        self.seen.add(key)
        if _is_episode(folder):
            found.append(_unitree(folder, self.robot_hint, self.confine))
            return
        if _is_dataset(folder):
            found.extend(_lerobot(folder, self.robot_hint))
            return
        try:
            with os.scandir(folder) as it:
                entries = sorted((e for e in it if not e.name.startswith(".")),
                                 key=lambda e: natural_key(e.name))
        except OSError:
            return
        for entry in entries:
            self.entry(entry, found)

    def entry(self, entry: os.DirEntry[str], found: list[EpisodeHandle]) -> None:
        try:
            is_dir = entry.is_dir()  # follows symbolic links
            is_file = not is_dir and entry.is_file()
            is_link = entry.is_symlink()
        except OSError:
            return
        path = Path(entry.path)
        mcap = is_file and entry.name.lower().endswith(MCAP_SUFFIX)
        if not (mcap or is_dir):
            return
        fmt = SourceFormat.MCAP if mcap else SourceFormat.UNITREE_JSON
        if is_link and self.confine is not None and not _inside(path, self.confine):
            found.append(_refused(path, fmt, _link_out(path, self.confine)))
            return
        if _undecodable(entry.name):
            inner: list[EpisodeHandle] = []
            if is_dir:
                self.folder(path, inner)
            if mcap or inner:
                found.append(_refused(path, fmt, f"the name {entry.name!r} is not valid "
                                                 "UTF-8: not read (rename it to assess it)"))
            return
        if mcap:
            found.append(_mcap(path, self.robot_hint, self.topics))
        else:
            self.folder(path, found)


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
