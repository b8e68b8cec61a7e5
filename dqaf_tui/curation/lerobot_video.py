"""Camera streams of an export, encoded with PyAV (already a dependency), one frame per row.

Row ``k`` of an exported episode has timestamp ``k / fps``; its video frame is the
camera image nearest in time to the row's *source* time (so a 5 fps camera under 30 Hz
telemetry repeats each image, and a LeRobot video cut to the kept rows keeps the frames
of those rows). Frames are encoded as LeRobot encodes them (``encode_video_frames``):
AV1 (``libsvtav1``, preset 12, ``crf`` 30, a keyframe every 2 frames, ``yuv420p``), or
H.264 (``libx264``, same GOP and ``crf``) where this PyAV build has no SVT-AV1.
Frame ``j`` of a file has ``pts = j`` in a ``1/fps`` time base, so a v3.0 file holding
several episodes places the episode starting at frame ``j0`` at ``from_timestamp =
j0 / fps``. The same frames and options give the same bytes (both encoders are
deterministic for a fixed thread count).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from dqaf_tui.episode import FrameSource

GOP = 2
CRF = 30
PIX_FMT = "yuv420p"


def codec_name() -> str:
    """``libsvtav1`` when PyAV has it, else ``libx264``."""
    import av

    try:
        av.codec.Codec("libsvtav1", "w")
    except Exception:  # UnknownCodecError and friends: fall back
        return "libx264"
    return "libsvtav1"


class CameraFrames:
    """The image of a camera nearest each source time; decodes each image once in a run
    of rows that share it (``read`` on a frame source is sequential and cheap)."""

    def __init__(self, source: FrameSource) -> None:
        self.source = source
        self.times = np.asarray(source.times(), dtype=np.float64)
        self._last: tuple[int, np.ndarray | None] | None = None

    def index_at(self, t: float) -> int:
        """Index of the frame nearest ``t`` (ties to the earlier one)."""
        n = len(self.times)
        i = int(np.searchsorted(self.times, t))
        if i >= n:
            return n - 1
        if i > 0 and t - self.times[i - 1] <= self.times[i] - t:
            return i - 1
        return i

    def bgr_at(self, t: float) -> np.ndarray | None:
        """The full-size BGR image nearest ``t``; None if it cannot be decoded."""
        i = self.index_at(t)
        if self._last is not None and self._last[0] == i:
            return self._last[1]
        img = self.source.read(i, max_side=None)
        self._last = (i, img)
        return img

    def close(self) -> None:
        close = getattr(self.source, "close", None)
        if callable(close):
            close()


@dataclass
class VideoFile:
    """One open output MP4 of one camera; ``frames`` written so far, ``bytes`` of
    encoded packets so far (what decides when a v3.0 file is full)."""

    path: Path
    fps: int
    width: int
    height: int
    codec: str
    frames: int = 0
    bytes: int = 0
    _container: Any = field(default=None, repr=False)
    _stream: Any = field(default=None, repr=False)

    def open(self) -> VideoFile:
        import av

        os.environ.setdefault("SVT_LOG", "1")  # SVT-AV1 prints its banner unless told
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._container = av.open(str(self.path), "w", format="mp4")
        opts = {"g": str(GOP), "crf": str(CRF)}
        if self.codec == "libsvtav1":
            opts["preset"] = "12"
        else:
            opts["threads"] = "1"
        stream = self._container.add_stream(self.codec, rate=Fraction(self.fps), options=opts)
        stream.width, stream.height, stream.pix_fmt = self.width, self.height, PIX_FMT
        self._stream = stream
        return self

    def add(self, bgr: np.ndarray) -> None:
        """Append one frame (BGR uint8, resized to the stream's size if it differs)."""
        import av

        if bgr.shape[0] != self.height or bgr.shape[1] != self.width:
            import cv2

            bgr = cv2.resize(bgr, (self.width, self.height), interpolation=cv2.INTER_AREA)
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(bgr), format="bgr24")
        frame.pts = self.frames
        self.frames += 1
        self._mux(self._stream.encode(frame))

    def _mux(self, packets: Any) -> None:
        for p in packets:
            self.bytes += p.size
            self._container.mux(p)

    def close(self) -> None:
        if self._container is None:
            return
        self._mux(self._stream.encode(None))
        self._container.close()
        self._container = None


def stream_info(path: Path) -> dict[str, Any]:
    """The ``info`` of a video feature, read from a written file (as LeRobot's
    ``get_video_info``)."""
    import av

    with av.open(str(path)) as c:
        s = c.streams.video[0]
        return {"video.height": int(s.height), "video.width": int(s.width),
                "video.codec": str(s.codec_context.codec.canonical_name
                                   if hasattr(s.codec_context.codec, "canonical_name")
                                   else s.codec_context.name),
                "video.pix_fmt": str(s.pix_fmt), "video.is_depth_map": False,
                "video.fps": int(s.base_rate) if s.base_rate else 0,
                "video.channels": 3, "has_audio": bool(c.streams.audio)}
