"""A camera frame at a moment of an episode, drawn in the terminal (textual-image).

The frame comes from :mod:`dqaf_tui.sources.frame_at` (which reads the recording,
any format, and caches it); finding the moment (the expert's, from the task file),
reading and decoding take tens of milliseconds, so all of it happens in a thread
worker, and the newest request wins. A request waits :data:`SETTLE_S` first: an
operator stepping through takes with ``n`` does not pay for the frames of the takes
passed over (decoding and drawing them would compete with the next step). Above the
image, a caption: the view's title (``operator``, ``expert``), and under it which
camera at which time, or why there is no frame.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.timer import Timer
from textual.worker import get_current_worker
from textual_image.widget import Image

from dqaf_tui.sources import frame_at as frames
from dqaf_tui.sources.frame_at import CameraFrame, FrameRequest
from dqaf_tui.widgets.text_block import TextBlock

SETTLE_S = 0.15
"""Seconds a frame request waits before it is read (a newer one replaces it)."""

Resolve = Callable[[], "FrameRequest | str"]
"""Finds the frame to show (off the UI thread), or says why there is none."""


def warm_up() -> None:
    """Import what the first frame needs (the recording reader, OpenCV, Pillow) ahead
    of it: importing them takes long enough to stall the screen."""
    from PIL import Image as PILImage  # noqa: F401

    frames.warm_up()


def to_pil(frame: CameraFrame) -> Any:
    """The frame's BGR image as an RGB PIL image (None without an image)."""
    if frame.image is None:
        return None
    from PIL import Image as PILImage

    return PILImage.fromarray(frame.image[:, :, ::-1].copy())


def frame_image(folder: Path, t: float, max_side: int = 320) -> tuple[Any, str]:
    """(RGB PIL image or None, caption) of the frame nearest ``t`` in the xr_teleoperate
    episode ``folder``."""
    frame = frames.frame_at(folder, t, max_side)
    return to_pil(frame), frame.caption


def caption_text(title: str, caption: str) -> Text:
    """Two lines above the image: the view's title, then the frame's caption (a frame
    is narrow: one line would cut the caption)."""
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(title, style="bold")
    text.append(f"\n{caption}")
    return text


class FrameView(Vertical):
    """One camera frame and its caption (see module docstring)."""

    DEFAULT_CSS = """
    FrameView { height: auto; width: 1fr; }
    FrameView > .frame-caption { color: $text-muted; }
    FrameView > Image { width: 28; height: 10; display: none; }
    FrameView.-has-frame > Image { display: block; }
    """

    def __init__(self, title: str = "frame", *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.title = title
        self.caption = ""
        self._pending: Timer | None = None

    def compose(self) -> ComposeResult:
        yield TextBlock(caption_text(self.title, ""), classes="frame-caption")
        yield Image(None)

    def show_at(self, path: str | None, t: float) -> None:
        """Show the frame nearest ``t`` seconds in the xr_teleoperate episode at
        ``path``."""
        if not path:
            self.show_request(lambda: "no camera frame (no episode path)", t)
            return
        self.show_request(lambda: FrameRequest(path, t), t)

    def show_request(self, resolve: Resolve, t: float) -> None:
        """Show the frame ``resolve`` finds (called in the worker), or its reason."""
        self.set_class(False, "-has-frame")
        self._caption(f"loading frame at {t:.1f} s…")
        self._cancel()
        self._pending = self.set_timer(SETTLE_S, lambda: self._load(resolve))

    def _cancel(self) -> None:
        if self._pending is not None:
            self._pending.stop()
            self._pending = None

    def clear(self) -> None:
        self._cancel()
        self.workers.cancel_group(self, "frame")
        self._set(None, "")

    @work(thread=True, exclusive=True, group="frame", exit_on_error=False)
    def _load(self, resolve: Resolve) -> None:
        request = resolve()
        if isinstance(request, str):
            image, caption = None, request
        else:
            frame = request.read()
            image, caption = to_pil(frame), frame.caption
        if not get_current_worker().is_cancelled:
            self.app.call_from_thread(self._set, image, caption)

    def _caption(self, caption: str) -> None:
        self.caption = caption
        self.query_one(".frame-caption", TextBlock).update(caption_text(self.title, caption))

    def _set(self, image: Any, caption: str) -> None:
        self._caption(caption)
        self.query_one(Image).image = image
        self.set_class(image is not None, "-has-frame")
