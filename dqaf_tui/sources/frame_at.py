"""The camera frame nearest a moment of a recorded episode, for a viewer to draw.

Reading an xr_teleoperate episode (its ``data.json``) takes tens of milliseconds, so
the last :data:`CACHE_SIZE` episodes read are kept, by folder and ``data.json``
modification time (a recording still growing is read again); the cache is shared by
threads. Call :func:`frame_at` off the UI thread: it reads and decodes. Where there is
no frame (another format, no cameras, files gone) the caption says why and the image
is None: an unreadable recording never raises here.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

    from dqaf_tui.episode import Episode, FrameSource

CACHE_SIZE = 4

_CACHE: OrderedDict[tuple[str, int], Episode] = OrderedDict()
_CACHE_LOCK = threading.Lock()


@dataclass(frozen=True)
class CameraFrame:
    """One frame to show: ``image`` (BGR, None when there is none) and its caption."""

    image: np.ndarray | None
    caption: str


def _episode(folder: Path) -> Episode | None:
    """The episode at ``folder`` (an xr_teleoperate folder), read once per version."""
    from dqaf_tui.sources.unitree_json import is_unitree_episode, read_unitree_episode

    if not is_unitree_episode(folder):
        return None
    key = (str(folder), (folder / "data.json").stat().st_mtime_ns)
    with _CACHE_LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    episode = read_unitree_episode(folder)
    with _CACHE_LOCK:
        _CACHE[key] = episode
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return episode


def warm_up() -> None:
    """Import the recording reader and OpenCV ahead of the first frame: importing them
    takes long enough to stall a screen that waits for it."""
    import cv2  # noqa: F401

    import dqaf_tui.sources.unitree_json  # noqa: F401


def _nearest(source: FrameSource, t: float) -> int:
    if hasattr(source, "nearest"):
        return int(source.nearest(t))
    times = list(source.times())
    return min(range(len(times)), key=lambda i: abs(times[i] - t)) if times else -1


def frame_at(folder: Path, t: float, max_side: int = 320) -> CameraFrame:
    """The frame of the first camera (by name) nearest ``t`` seconds in ``folder``,
    its longer side at most ``max_side``."""
    try:
        episode = _episode(folder)
    except Exception as exc:  # any unreadable recording: say so, never raise into a viewer
        return CameraFrame(None, f"no camera frame ({exc})")
    if episode is None or not episode.frames:
        return CameraFrame(None, "no camera frames for this episode")
    camera = sorted(episode.frames)[0]
    source = episode.frames[camera]
    index = _nearest(source, t)
    img = source.read(index, max_side=max_side) if index >= 0 else None
    if img is None:
        return CameraFrame(None, f"{camera}: no frame at {t:.1f} s")
    at = float(source.times()[index])
    return CameraFrame(img, f"{camera} at {at:.1f} s")
