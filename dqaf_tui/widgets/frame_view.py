"""The camera frame at a moment of the episode, drawn in the terminal (textual-image).

Reading the episode (its ``data.json``) and decoding a JPEG take tens of milliseconds,
so both happen in a thread worker; the newest request wins. Episodes are cached by
folder and file modification time (a recording still growing is read again). Where
there is no frame (another format, no cameras, files gone), the caption says so.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from pathlib import Path
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.worker import get_current_worker
from textual_image.widget import Image

from dqaf_tui.widgets.text_block import TextBlock

_CACHE: OrderedDict[tuple[str, int], Any] = OrderedDict()
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 4


def _episode(folder: Path) -> Any:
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
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return episode


def warm_up() -> None:
    """Import the frame reader's modules (the recording reader, OpenCV, Pillow) ahead
    of the first frame: importing them takes long enough to stall the screen."""
    import cv2  # noqa: F401
    from PIL import Image as PILImage  # noqa: F401

    import dqaf_tui.sources.unitree_json  # noqa: F401


def _nearest(source: Any, t: float) -> int:
    if hasattr(source, "nearest"):
        return int(source.nearest(t))
    times = list(source.times())
    return min(range(len(times)), key=lambda i: abs(times[i] - t)) if times else -1


def read_frame(folder: Path, t: float, max_side: int = 320) -> tuple[Any, str]:
    """(RGB PIL image or None, caption) of the frame nearest ``t`` in ``folder``."""
    try:
        episode = _episode(folder)
    except Exception as exc:  # any unreadable recording: say so, never raise into the UI
        return None, f"no camera frame ({exc})"
    if episode is None or not episode.frames:
        return None, "no camera frames for this episode"
    camera = sorted(episode.frames)[0]
    source = episode.frames[camera]
    index = _nearest(source, t)
    img = source.read(index, max_side=max_side) if index >= 0 else None
    if img is None:
        return None, f"{camera}: no frame at {t:.1f} s"
    from PIL import Image as PILImage

    at = float(source.times()[index])
    return PILImage.fromarray(img[:, :, ::-1].copy()), f"{camera} at {at:.1f} s"


class FrameView(Vertical):
    """One camera frame and its caption (see module docstring)."""

    DEFAULT_CSS = """
    FrameView { height: auto; }
    FrameView > #frame-caption { color: $text-muted; }
    FrameView > Image { width: 40; height: 12; display: none; }
    FrameView.-has-frame > Image { display: block; }
    """

    def compose(self) -> ComposeResult:
        yield TextBlock(id="frame-caption")
        yield Image(None)

    def show_at(self, path: str | None, t: float) -> None:
        """Show the frame nearest ``t`` seconds in the episode at ``path``."""
        self.set_class(False, "-has-frame")
        if not path:
            self._set(None, "no camera frame (no episode path)")
            return
        caption = self.query_one("#frame-caption", TextBlock)
        caption.update(Text(f"loading frame at {t:.1f} s…"))
        self._load(Path(path), t)

    def clear(self) -> None:
        self.workers.cancel_group(self, "frame")
        self._set(None, "")

    @work(thread=True, exclusive=True, group="frame", exit_on_error=False)
    def _load(self, folder: Path, t: float) -> None:
        image, caption = read_frame(folder, t)
        if not get_current_worker().is_cancelled:
            self.app.call_from_thread(self._set, image, caption)

    def _set(self, image: Any, caption: str) -> None:
        self.query_one("#frame-caption", TextBlock).update(Text(caption))
        self.query_one(Image).image = image
        self.set_class(image is not None, "-has-frame")
