"""The recorded episode behind a report, read once for the viewers that need its arrays
or camera frames (the frame beside the evidence, the per-step telemetry traces).

A report names its episode by path, id and format (``EpisodeInfo``): an xr_teleoperate
folder, an ``.mcap`` file, or a LeRobot dataset root and the episode's id in it
(``<root>#<id>``, as ``sources.detect.discover_one`` reads it). The last
:data:`CACHE_SIZE` episodes read are kept, by that name and the modification time of
the file that grows while recording (``data.json``; the path itself for the other
formats), so a recording still being written is read again. Thread-safe; call
:func:`load_episode` off the UI thread: it reads the recording.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dqaf_tui.episode import Episode

CACHE_SIZE = 4

_CACHE: OrderedDict[tuple[str, str, int], Episode] = OrderedDict()
"""(reference as ``discover_one`` reads it, robot hint, modification time) -> episode."""
_LOCK = threading.Lock()


def _stamp(path: Path, fmt: str) -> int:
    target = path / "data.json" if fmt == "unitree_json" else path
    return target.stat().st_mtime_ns


def _reference(path: Path, episode_id: str, fmt: str) -> str:
    return f"{path}#{episode_id}" if fmt == "lerobot" and episode_id else str(path)


def load_episode(path: Path | str, episode_id: str = "", fmt: str = "unitree_json",
                 robot: str | None = None) -> Episode:
    """The episode ``episode_id`` at ``path`` in format ``fmt`` (a report's
    ``episode.path``, ``.id`` and ``.format``), read once per version of its files.
    Raises what the readers raise (``DqafError``, ``OSError``) when it cannot be read."""
    path = Path(path)
    return _cached(_reference(path, episode_id, fmt), _stamp(path, fmt), robot)


def load_reference(ref: Path | str, robot: str | None = None) -> Episode:
    """The episode a task file's ``[reference]`` names (a path, or ``<dataset>#<id>``),
    read once per version of its files; raises as :func:`load_episode`."""
    path = Path(ref)
    base = Path(str(ref).rpartition("#")[0]) if not path.exists() and "#" in str(ref) \
        else path
    fmt = "unitree_json" if (base / "data.json").exists() else "other"
    return _cached(str(ref), _stamp(base, fmt), robot)


def _cached(ref: str, stamp: int, robot: str | None) -> Episode:
    from dqaf_tui.sources.detect import discover_one

    key = (ref, robot or "", stamp)
    with _LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    episode = discover_one(ref, robot_hint=robot or None).load()
    with _LOCK:
        _CACHE[key] = episode
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return episode
