"""The camera frame nearest a moment of a recorded episode, for a viewer to draw.

Any format with cameras: the JPEG files of an xr_teleoperate folder, the MP4 video of
a LeRobot episode (decoded by ``sources.video``), the images of an MCAP recording. The
episode is read through :mod:`dqaf_tui.sources.episode_cache` (once per version of its
files). Call :func:`frame_at` off the UI thread: it reads and decodes; reads are
serialized (a video decoder keeps its position and is not safe to share between
threads, and two viewers may show the same episode). Where there is no frame (no
cameras, a video file missing, files gone) the caption says why and the image is None:
an unreadable recording never raises here.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.sources.episode_cache import load_episode, load_reference

if TYPE_CHECKING:
    import numpy as np

    from dqaf_tui.episode import Episode, FrameSource

_READ_LOCK = threading.Lock()


@dataclass(frozen=True)
class CameraFrame:
    """One frame to show: ``image`` (BGR, None when there is none) and its caption."""

    image: np.ndarray | None
    caption: str


@dataclass(frozen=True)
class FrameRequest:
    """Which frame to show: ``t`` seconds into the episode ``episode_id`` at ``path`` in
    format ``fmt`` (a report's ``episode`` fields), or, with ``reference``, into the
    episode ``path`` names as a task file's ``[reference]`` does."""

    path: str
    t: float
    episode_id: str = ""
    fmt: str = "unitree_json"
    robot: str | None = None
    reference: bool = False
    note: str = ""
    """Appended to the caption of a frame found (e.g. how the moment was chosen)."""

    def read(self, max_side: int = 320) -> CameraFrame:
        """The frame (:func:`frame_at` or :func:`reference_frame_at`)."""
        if self.reference:
            frame = reference_frame_at(self.path, self.t, max_side, robot=self.robot)
        else:
            frame = frame_at(self.path, self.t, max_side, episode_id=self.episode_id,
                             fmt=self.fmt, robot=self.robot)
        if self.note and frame.image is not None:
            return CameraFrame(frame.image, f"{frame.caption} ({self.note})")
        return frame


def warm_up() -> None:
    """Import the recording readers and OpenCV ahead of the first frame: importing them
    takes long enough to stall a screen that waits for it."""
    import cv2  # noqa: F401

    import dqaf_tui.sources.detect
    import dqaf_tui.sources.unitree_json  # noqa: F401


def _nearest(source: FrameSource, t: float) -> int:
    nearest = getattr(source, "nearest", None)
    if callable(nearest):
        return int(nearest(t))
    import numpy as np

    times = np.asarray(source.times(), dtype=np.float64)
    if times.size == 0:
        return -1
    return int(np.argmin(np.abs(times - t)))


def frame_at(path: Path | str, t: float, max_side: int = 320, *, episode_id: str = "",
             fmt: str = "unitree_json", robot: str | None = None) -> CameraFrame:
    """The frame of the first camera (by name) nearest ``t`` seconds in the episode
    ``episode_id`` at ``path`` in format ``fmt`` (a report's ``episode`` fields), its
    longer side at most ``max_side``."""
    try:
        episode = load_episode(Path(path), episode_id, fmt, robot)
    except Exception as exc:  # any unreadable recording: say so, never raise into a viewer
        return CameraFrame(None, f"no camera frame ({exc})")
    return _frame(episode, t, max_side)


def reference_frame_at(ref: Path | str, t: float, max_side: int = 320, *,
                       robot: str | None = None) -> CameraFrame:
    """:func:`frame_at` for the episode a task file's ``[reference]`` names."""
    try:
        episode = load_reference(ref, robot)
    except Exception as exc:  # as frame_at: a caption, never an exception
        return CameraFrame(None, f"no camera frame ({exc})")
    return _frame(episode, t, max_side)


def _frame(episode: Episode, t: float, max_side: int) -> CameraFrame:
    if not episode.frames:
        missing = [w for w in episode.warnings if "video" in w or "camera" in w]
        return CameraFrame(None, "no camera frames for this episode"
                           + (f" ({missing[0]})" if missing else ""))
    camera = sorted(episode.frames)[0]
    source = episode.frames[camera]
    with _READ_LOCK:
        index = _nearest(source, t)
        img = source.read(index, max_side=max_side) if index >= 0 else None
        at = float(source.times()[index]) if index >= 0 else t
    if img is None:
        return CameraFrame(None, f"{camera}: no frame at {t:.1f} s")
    return CameraFrame(img, f"{camera} at {at:.1f} s")
