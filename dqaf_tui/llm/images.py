"""Frames for the VLM: camera choice, clip sampling, downscaled JPEG as base64.

Contract: only the frames a call needs are decoded (``FrameSource.read``), downscaled
to ``max_side`` on the long side (~448 px, ``ollama.md``) and JPEG-encoded; images go
to the server as base64 without a ``data:`` prefix. A frame that cannot be decoded is
skipped, never an exception.
"""

from __future__ import annotations

import base64
from collections.abc import Mapping

import numpy as np

from dqaf_tui.episode import FrameSource
from dqaf_tui.sources.frames import downscale

#: Head camera names in order of preference (xr_teleoperate, LeRobot G1, ALOHA-style).
HEAD_CAMERAS = ("color_0", "cam_high", "observation.images.cam_high", "head", "cam_head")


def pick_camera(frames: Mapping[str, FrameSource], preferred: str | None = None) -> str | None:
    """The camera to judge from: ``preferred`` if present, else the head camera
    (``color_0`` / ``cam_high`` / a name containing ``high`` or ``head``), else the
    first camera in sorted order; None when there is no camera."""
    if not frames:
        return None
    if preferred and preferred in frames:
        return preferred
    for name in HEAD_CAMERAS:
        if name in frames:
            return name
    for name in sorted(frames):
        low = name.lower()
        if "cam_high" in low or "head" in low:
            return name
    return sorted(frames)[0]


def encode_jpeg(img: np.ndarray, max_side: int = 448, quality: int = 85) -> bytes | None:
    """JPEG bytes of a BGR image downscaled to ``max_side``; None if encoding fails."""
    import cv2

    small = downscale(img, max_side)
    ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return buf.tobytes() if ok else None


def to_base64(data: bytes) -> str:
    """Plain base64 (no ``data:`` prefix), as the chat API wants it."""
    return base64.b64encode(data).decode("ascii")


def frame_b64(source: FrameSource, index: int, max_side: int = 448,
              quality: int = 85) -> str | None:
    """Frame ``index`` of ``source`` as base64 JPEG, or None if it cannot be decoded."""
    img = source.read(index, max_side=max_side)
    if img is None:
        return None
    data = encode_jpeg(img, max_side, quality)
    return None if data is None else to_base64(data)


def index_at_or_before(times: np.ndarray, t: float) -> int:
    """Index of the last frame with time <= ``t`` (-1 when none)."""
    return int(np.searchsorted(times, t + 1e-9, side="right")) - 1


def nearest_index(times: np.ndarray, t: float) -> int:
    """Index of the frame closest in time to ``t`` (-1 when there is none)."""
    if len(times) == 0:
        return -1
    i = int(np.searchsorted(times, t))
    if i >= len(times):
        return len(times) - 1
    if i > 0 and t - times[i - 1] <= times[i] - t:
        return i - 1
    return i


def clip_indices(times: np.ndarray, t: float, n: int = 5, span: float = 2.5) -> list[int]:
    """``n`` frame indices spread evenly over ``[t - span, t]`` (never after ``t``),
    increasing and without repeats: the motion clip of one update (``method.md``)."""
    last = index_at_or_before(times, t)
    if last < 0:
        return []
    targets = np.linspace(max(float(times[0]), t - span), t, n) if n > 1 else np.array([t])
    out: list[int] = []
    for target in targets:
        i = min(max(index_at_or_before(times, float(target)), 0), last)
        if not out or i > out[-1]:
            out.append(i)
    return out
