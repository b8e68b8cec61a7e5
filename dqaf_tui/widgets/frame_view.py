"""The camera frame at a moment of the episode, drawn in the terminal (textual-image).

The frame comes from :func:`dqaf_tui.sources.frame_at.frame_at` (which reads the
recording and caches it); reading it and decoding a JPEG take tens of milliseconds,
so both happen in a thread worker, and the newest request wins. Where there is no
frame, the caption says why.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.worker import get_current_worker
from textual_image.widget import Image

from dqaf_tui.sources import frame_at as frames
from dqaf_tui.widgets.text_block import TextBlock


def warm_up() -> None:
    """Import what the first frame needs (the recording reader, OpenCV, Pillow) ahead
    of it: importing them takes long enough to stall the screen."""
    from PIL import Image as PILImage  # noqa: F401

    frames.warm_up()


def frame_image(folder: Path, t: float, max_side: int = 320) -> tuple[Any, str]:
    """(RGB PIL image or None, caption) of the frame nearest ``t`` in ``folder``."""
    frame = frames.frame_at(folder, t, max_side)
    if frame.image is None:
        return None, frame.caption
    from PIL import Image as PILImage

    return PILImage.fromarray(frame.image[:, :, ::-1].copy()), frame.caption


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
        image, caption = frame_image(folder, t)
        if not get_current_worker().is_cancelled:
            self.app.call_from_thread(self._set, image, caption)

    def _set(self, image: Any, caption: str) -> None:
        self.query_one("#frame-caption", TextBlock).update(Text(caption))
        self.query_one(Image).image = image
        self.set_class(image is not None, "-has-frame")
