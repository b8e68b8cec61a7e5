"""Lazy camera frame sources: nothing is decoded until a frame is asked for."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


def downscale(img: np.ndarray, max_side: int | None) -> np.ndarray:
    """Resize (area interpolation) so that the longer side is at most ``max_side``."""
    if max_side is None:
        return img
    h, w = img.shape[:2]
    s = max(h, w)
    if s <= max_side:
        return img
    import cv2

    f = max_side / s
    return cv2.resize(img, (max(1, round(w * f)), max(1, round(h * f))),
                      interpolation=cv2.INTER_AREA)


@dataclass
class JpegFrames:
    """One camera of an xr_teleoperate episode: one JPEG file per frame."""

    camera: str
    _times: np.ndarray
    paths: list[Path]

    def times(self) -> np.ndarray:
        return self._times

    def __len__(self) -> int:
        return len(self.paths)

    def read(self, index: int, max_side: int | None = 448) -> np.ndarray | None:
        """BGR image of frame ``index``, or None if the file is unreadable."""
        if not 0 <= index < len(self.paths):
            return None
        import cv2

        img = cv2.imread(str(self.paths[index]), cv2.IMREAD_COLOR)
        return None if img is None else downscale(img, max_side)

    def nearest(self, t: float) -> int:
        """Index of the frame closest in time to ``t`` (-1 when there is none)."""
        if len(self._times) == 0:
            return -1
        i = int(np.searchsorted(self._times, t))
        if i >= len(self._times):
            return len(self._times) - 1
        if i > 0 and t - self._times[i - 1] <= self._times[i] - t:
            return i - 1
        return i
