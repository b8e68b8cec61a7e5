"""Frames of an MP4 video (any codec PyAV decodes, AV1 included), decoded on demand.

:func:`probe_video` is the cheap check made when an episode is read: it opens the file,
lists the presentation times of the episode's frames by demuxing packets (no frame is
decoded except the first, to prove the stream decodes) and closes the file. A stream
that opens but yields no frame is a failure, never an empty video.

The probe decodes that frame on one thread when the decoder runs threads of its own
(dav1d, the AV1 decoder of LeRobot datasets): starting and joining them costs more
than the frame, and such a decoder reports a broken frame from the same call either
way. A decoder with FFmpeg's frame threads (H.264, HEVC) keeps them: they defer a
broken frame's error to the next call, which the message names, so one thread would
change what a broken video's warning says.

An AV1 track of an MP4 file is listed from the file's index when FFmpeg takes its times
from that index unchanged (``mp4_index``: no packet read, 3.2 -> 0.5 ms for a real 13 s
video); when it does not (a cut file, an edit list, composition offsets), its packets
are listed without FFmpeg's AV1 parser
(``fflags=+noparse``): the parser copies every packet to read its frame header, which
is a third of the probe's demuxing, and changes no time, size or count there (the MP4
index gives them); the keyframe flags are then the file's sync samples, the ones
FFmpeg's own seeks use, rather than the frame headers'. Any other file, and one that
does not open so, is demuxed as FFmpeg opens it by default; the first frame is always
decoded from a file opened by default.

:class:`VideoFrames` then serves ``read(index)``: the container is opened at the first
read and kept; a read seeks to the keyframe at or before the frame and decodes forward,
except when decoding on from the last frame decoded costs fewer frames than the seek
would (keyframe positions come from the probe's packet flags). LeRobot v3.0 packs
several episodes per file: ``from_timestamp`` and ``to_timestamp`` select the episode's
span and ``times()`` restarts at 0 there.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dqaf_tui.sources.frames import downscale
from dqaf_tui.sources.mp4_index import read_av1_index, span

#: A seek costs about as much as decoding this many frames (decoder flush and restart).
_SEEK_COST = 4


class VideoProbeError(Exception):
    """The video cannot be used; the message says why, in words."""


@dataclass
class VideoFrames:
    """One camera of one episode: frames ``pts[i]`` (stream time base) of ``path``.

    ``times()`` are seconds from the episode's start in the file (``from_timestamp``).
    ``read`` never raises: it returns None when a frame cannot be decoded.
    """

    camera: str
    path: Path
    pts: np.ndarray
    time_base: float
    from_timestamp: float = 0.0
    key_pts: np.ndarray | None = None
    _container: Any = field(default=None, repr=False)
    _frames: Any = field(default=None, repr=False)
    _last_pts: int | None = field(default=None, repr=False)
    _pending: Any = field(default=None, repr=False)

    def times(self) -> np.ndarray:
        return self.pts.astype(np.float64) * self.time_base - self.from_timestamp

    def __len__(self) -> int:
        return len(self.pts)

    def read(self, index: int, max_side: int | None = 448) -> np.ndarray | None:
        """BGR uint8 frame ``index`` of ``times()``, downscaled; None if undecodable."""
        if not 0 <= index < len(self.pts):
            return None
        try:
            frame = self._decode(int(self.pts[index]))
        except Exception:  # any PyAV/FFmpeg failure reads as "no frame", never a crash
            self._reset()
            return None
        if frame is None:
            return None
        return downscale(frame.to_ndarray(format="bgr24"), max_side)

    def _open(self, *, probing: bool = False) -> Any:
        """The container, opened at the first call: its decoder on FFmpeg's threads
        (``AUTO``), or with ``probing`` on one thread when it threads itself (module
        docstring)."""
        if self._container is None:
            import av

            self._container = av.open(str(self.path))
            stream = self._container.streams.video[0]
            if probing and not _has_frame_threads(stream):
                stream.codec_context.thread_count = 1
            else:
                stream.thread_type = "AUTO"
        return self._container

    def _decode(self, target: int) -> Any:
        container = self._open()
        stream = container.streams.video[0]
        if self._pending is not None and self._pending.pts == target:
            return self._pending
        if not self._decode_on(target):
            container.seek(target, stream=stream, backward=True, any_frame=False)
            self._frames = container.decode(stream)
            self._pending = None
        for frame in self._frames:
            if frame.pts is None:
                continue
            self._last_pts = frame.pts
            if frame.pts >= target:
                self._pending = frame
                return frame
        self._frames = None
        return None

    def _decode_on(self, target: int) -> bool:
        """Whether decoding on from the last frame beats seeking to the keyframe."""
        last = self._last_pts
        if last is None or self._frames is None or last >= target:
            return False
        i_target = int(np.searchsorted(self.pts, target))
        forward = i_target - int(np.searchsorted(self.pts, last))
        if self.key_pts is None or len(self.key_pts) == 0:
            return forward <= _SEEK_COST
        k = int(np.searchsorted(self.key_pts, target, side="right")) - 1
        key = int(self.key_pts[k]) if k >= 0 else int(self.pts[0])
        return forward <= i_target - int(np.searchsorted(self.pts, key)) + _SEEK_COST

    def _reset(self) -> None:
        self.close()

    def close(self) -> None:
        """Release the file (it is reopened by the next read)."""
        if self._container is not None:
            with contextlib.suppress(Exception):
                self._container.close()
        self._container = None
        self._frames = None
        self._last_pts = None
        self._pending = None

    def __del__(self) -> None:
        self.close()


def probe_video(path: Path, camera: str, from_timestamp: float = 0.0,
                to_timestamp: float | None = None, fps: float | None = None,
                ) -> VideoFrames:
    """The frames of ``path`` in ``[from_timestamp, to_timestamp)`` (seconds, half a
    frame of tolerance), as a :class:`VideoFrames`.

    Raises :class:`VideoProbeError` when the file cannot be opened, holds no video
    stream, has no frame in the span, or its first frame does not decode: it is
    :func:`check_decodes` of :func:`demux_video`.
    """
    return check_decodes(demux_video(path, camera, from_timestamp, to_timestamp, fps))


def demux_video(path: Path, camera: str, from_timestamp: float = 0.0,
                to_timestamp: float | None = None, fps: float | None = None,
                ) -> VideoFrames:
    """The frames of ``path`` in the span, found by demuxing its packets (the first
    part of :func:`probe_video`); nothing decoded yet, the file closed. Raises
    :class:`VideoProbeError` when the file cannot be opened, holds no video stream or
    no frame in the span. An AV1 track of an MP4 file is listed from the file's index
    when its times are the index's (``mp4_index``), else by FFmpeg's demuxer."""
    index = read_av1_index(path) if fps else None
    if index is not None:
        half = 0.5 / float(fps or 0.0)
        hi = None if to_timestamp is None else to_timestamp - half
        listed, keyframes = span(index, from_timestamp - half, hi, from_timestamp)
        if not len(listed):
            raise VideoProbeError("opened but holds no frames in the episode's span")
        return VideoFrames(camera, path, listed, 1.0 / index.time_scale, from_timestamp,
                           keyframes)
    import av

    container = _av1_in_mp4(path)
    try:
        if container is None:
            container = av.open(str(path))
    except Exception as e:  # FFmpeg errors are OSError/ValueError subclasses, and more
        raise VideoProbeError(f"cannot be opened ({e})") from None
    try:
        if not container.streams.video:
            raise VideoProbeError("holds no video stream")
        stream = container.streams.video[0]
        if stream.time_base is None:
            raise VideoProbeError("video stream has no time base")
        tb = float(stream.time_base)
        rate = fps or (float(stream.average_rate) if stream.average_rate else 30.0)
        half = 0.5 / rate
        lo = from_timestamp - half
        hi = None if to_timestamp is None else to_timestamp - half
        if from_timestamp > 0:
            container.seek(max(0, int(lo / tb)), stream=stream, backward=True)
        pts: list[int] = []
        keys: list[int] = []
        try:
            for packet in container.demux(stream):
                t = packet.pts  # an int, or None
                if t is None or packet.size == 0:
                    continue
                s = t * tb
                if hi is not None and s >= hi + 2.0:  # past the span (reordering margin)
                    break
                if packet.is_keyframe:
                    keys.append(t)
                if s >= lo and (hi is None or s < hi):
                    pts.append(t)
        except Exception as e:
            if not pts:
                raise VideoProbeError(f"cannot be demuxed ({e})") from None
        if not pts:
            raise VideoProbeError("opened but holds no frames in the episode's span")
        out = VideoFrames(camera, path, np.unique(np.asarray(pts, dtype=np.int64)), tb,
                          from_timestamp, np.unique(np.asarray(keys, dtype=np.int64)))
    except VideoProbeError:
        container.close()
        raise
    except Exception as e:
        container.close()
        raise VideoProbeError(f"cannot be read ({e})") from None
    container.close()
    return out


def _av1_in_mp4(path: Path) -> Any:
    """``path`` opened without FFmpeg's parsers if it is an MP4 file whose first video
    stream is AV1 (module docstring), else None (closed again, or not opened)."""
    import av

    try:
        container = av.open(str(path), options={"fflags": "+noparse"})
    except Exception:  # opened by default next: its error is the one reported
        return None
    try:
        video = container.streams.video
        if video and "mp4" in container.format.name.split(",") \
                and video[0].codec_context.codec.canonical_name == "av1":
            return container
    except Exception:
        pass
    container.close()
    return None


def check_decodes(out: VideoFrames) -> VideoFrames:
    """``out`` (from :func:`demux_video`) once its first frame has decoded (the second
    part of :func:`probe_video`), the file closed again. Raises
    :class:`VideoProbeError` when it does not. FFmpeg decodes without Python's lock
    held, so another thread may run this while the caller goes on."""
    try:
        out._open(probing=True)
        first = out._decode(int(out.pts[0]))
    except Exception as e:
        out.close()
        raise VideoProbeError(f"does not decode ({e})") from None
    if first is None:
        out.close()
        raise VideoProbeError("opened but no frame decodes")
    out.close()
    return out


def _has_frame_threads(stream: Any) -> bool:
    """Whether the stream's decoder uses FFmpeg's frame threads (module docstring); a
    decoder that cannot say is taken as one that does (it keeps its threads)."""
    from av.codec.codec import Capabilities

    try:
        caps = stream.codec_context.codec.capabilities
    except Exception:  # no decoder for the stream: the decode says so, as before
        return True
    return bool(caps & Capabilities.frame_threads)
