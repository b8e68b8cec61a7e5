"""Lazy camera frame sources: nothing is decoded until a frame is asked for."""

from __future__ import annotations

import os
from collections.abc import Sequence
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


class JpegFrames:
    """One camera of an xr_teleoperate episode: one JPEG file per frame.

    Give either ``paths`` or a ``directory`` and the file ``names`` in it; the second
    form builds no Path objects until ``paths`` is asked for (an episode references
    thousands of images).
    """

    def __init__(self, camera: str, times: np.ndarray, paths: Sequence[Path] | None = None,
                 *, directory: Path | None = None, names: Sequence[str] | None = None,
                 ) -> None:
        self.camera = camera
        self._times = np.asarray(times, dtype=np.float64)
        if paths is not None:
            self._paths: list[Path] | None = [Path(p) for p in paths]
            self._files = [str(p) for p in self._paths]
        elif directory is not None and names is not None:
            self._paths = None
            self._dir = Path(directory)
            prefix = os.path.join(self._dir, "")
            self._files = [prefix + n for n in names]
        else:
            raise ValueError("JpegFrames needs paths, or a directory and names")
        if len(self._files) != len(self._times):
            raise ValueError(f"camera {camera}: {len(self._files)} files for "
                             f"{len(self._times)} times")

    @property
    def paths(self) -> list[Path]:
        """The image file of every frame, in time order."""
        if self._paths is None:
            self._paths = [Path(f) for f in self._files]
        return self._paths

    def times(self) -> np.ndarray:
        return self._times

    def __len__(self) -> int:
        return len(self._files)

    def read(self, index: int, max_side: int | None = 448) -> np.ndarray | None:
        """BGR image of frame ``index``, or None if the file is missing or unreadable."""
        if not 0 <= index < len(self._files):
            return None
        import cv2

        try:
            img = cv2.imread(self._files[index], cv2.IMREAD_COLOR)
        except cv2.error:
            return None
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
