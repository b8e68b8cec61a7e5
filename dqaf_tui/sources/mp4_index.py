"""The sample table of an MP4 file's AV1 video track, read from its ``moov`` box.

A LeRobot episode's probe needs the times of the episode's frames and which are
keyframes; demuxing lists them by reading every packet through FFmpeg (a Python object
per packet: about 5 us each, 2 ms for a 13 s video). The MP4 index already holds them:

- ``mdhd``: the track's time scale ``S`` (the stream's time base is ``1 / S``);
- ``stts``: runs of (count, delta); sample ``i``'s decode time ``dts_i = sum_(j<i)
  delta_j`` (from 0);
- ``stss``: the sync samples (1-based), the keyframes; absent: every sample is one;
- ``stsz``: each sample's size; ``stsc`` + ``stco``/``co64``: each sample's byte
  offset (samples of a chunk lie back to back from its offset).

FFmpeg's ``mov`` demuxer gives packet ``i`` the time ``pts_i = dts_i`` when the track
has no ``ctts`` (composition offsets) and its edit list is absent or one edit that
starts at media time 0 at rate 1 and covers every sample. :func:`read_av1_index`
answers only for such a file (that is what a LeRobot recording holds), whose samples
all lie inside the file, and whose first video track is AV1 (sample entry ``av01``);
for anything else (another codec, composition offsets, an edit that shifts or cuts,
fragments, a sample past the end of a cut file, a box that does not parse) it returns
None and the caller demuxes with FFmpeg as before, which also words any error.

:func:`span` then selects an episode's frames as that demux loop does: after a seek
back to the keyframe at or before the span's start (the first sample when there is
none), every sample up to the first one ``2 s`` past the span's end, the span's samples
``lo <= t < hi`` listed, its keyframes kept.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

#: Boxes that only hold other boxes, on the way from ``moov`` to a track's sample table.
_CONTAINERS = frozenset({b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts"})
#: The most of a ``moov`` box read (a 1-hour 60 fps track's tables are ~2.5 MB).
_MAX_MOOV = 64 << 20


@dataclass(frozen=True)
class TrackIndex:
    """The first video track of an MP4 file: ``dts`` (N,) sample times in units of
    ``1 / time_scale``, non-decreasing; ``keyframe`` (N,) bool; ``size`` (N,) bytes."""

    time_scale: int
    dts: np.ndarray
    keyframe: np.ndarray
    size: np.ndarray


class _Malformed(Exception):
    """A box that does not parse as the specification says: the caller falls back."""


def _boxes(data: bytes, start: int, end: int) -> list[tuple[bytes, int, int]]:
    """``(type, body_start, body_end)`` of the boxes in ``data[start:end]``."""
    out: list[tuple[bytes, int, int]] = []
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack_from(">I4s", data, pos)
        head = 8
        if size == 1:
            if pos + 16 > end:
                raise _Malformed
            size = struct.unpack_from(">Q", data, pos + 8)[0]
            head = 16
        elif size == 0:
            size = end - pos
        if size < head or pos + size > end:
            raise _Malformed
        out.append((kind, pos + head, pos + size))
        pos += size
    return out


def _find(data: bytes, start: int, end: int, kind: bytes) -> list[tuple[int, int]]:
    return [(a, b) for k, a, b in _boxes(data, start, end) if k == kind]


def _moov(f: BinaryIO, file_size: int) -> bytes | None:
    """The body of the file's one ``moov`` box (None: not an MP4 file as expected)."""
    head = f.read(8)
    if len(head) < 8 or head[4:8] != b"ftyp":
        return None
    pos, found = 0, None
    while pos + 8 <= file_size:
        f.seek(pos)
        head = f.read(16)
        size, kind = struct.unpack_from(">I4s", head)
        skip = 8
        if size == 1 and len(head) == 16:
            size, skip = struct.unpack_from(">Q", head, 8)[0], 16
        elif size == 0:
            size = file_size - pos
        if size < skip or pos + size > file_size:
            return None  # cut short: FFmpeg words what this is
        if kind == b"moof":
            return None  # fragmented
        if kind == b"moov":
            if found is not None or size - skip > _MAX_MOOV:
                return None
            f.seek(pos + skip)
            found = f.read(size - skip)
        pos += size
    return found


def _full(data: bytes, start: int) -> tuple[int, int]:
    """A full box's version and the offset of what follows its version and flags."""
    return data[start], start + 4


def _video_track(moov: bytes) -> tuple[int, int] | None:
    for a, b in _find(moov, 0, len(moov), b"trak"):
        for ma, mb in _find(moov, a, b, b"mdia"):
            for ha, _ in _find(moov, ma, mb, b"hdlr"):
                if moov[ha + 8:ha + 12] == b"vide":
                    return a, b
    return None


def _one(data: bytes, start: int, end: int, kind: bytes) -> tuple[int, int]:
    found = _find(data, start, end, kind)
    if len(found) != 1:
        raise _Malformed
    return found[0]


def _read(data: bytes, fmt: str, at: int, end: int) -> tuple[int, ...]:
    """``struct.unpack_from(fmt, data, at)`` of a field that must end by ``end``."""
    if at + struct.calcsize(fmt) > end:
        raise _Malformed
    return struct.unpack_from(fmt, data, at)


def _table(data: bytes, at: int, count: int, fmt: str, end: int) -> np.ndarray:
    if at + struct.calcsize(">" + fmt) * count > end:
        raise _Malformed
    return np.frombuffer(data, dtype=np.dtype(">" + fmt), count=count, offset=at)


def _samples(moov: bytes, trak: tuple[int, int], file_size: int,
             movie_scale: int) -> TrackIndex | None:
    ta, tb = trak
    ma, mb = _one(moov, ta, tb, b"mdia")
    ha, he = _one(moov, ma, mb, b"mdhd")
    version, at = _full(moov, ha)
    (scale,) = _read(moov, ">I", at + (16 if version == 1 else 8), he)
    ia, ib = _one(moov, ma, mb, b"minf")
    sa, sb = _one(moov, ia, ib, b"stbl")
    kinds = {k for k, _, _ in _boxes(moov, sa, sb)}
    if b"ctts" in kinds or scale == 0:
        return None
    da, db = _one(moov, sa, sb, b"stsd")
    entries = _boxes(moov, da + 8, db)
    if not entries or entries[0][0] != b"av01":
        return None

    a, b = _one(moov, sa, sb, b"stts")
    (runs,) = _read(moov, ">I", a + 4, b)
    tts = _table(moov, a + 8, 2 * runs, "I", b).reshape(-1, 2).astype(np.int64)
    deltas = np.repeat(tts[:, 1], tts[:, 0])
    n = len(deltas)
    dts = np.concatenate([[0], np.cumsum(deltas)[:-1]]).astype(np.int64) if n else deltas

    a, b = _one(moov, sa, sb, b"stsz")
    fixed, count = _read(moov, ">II", a + 4, b)
    size = (np.full(count, fixed, dtype=np.int64) if fixed
            else _table(moov, a + 12, count, "I", b).astype(np.int64))
    if count != n:
        return None

    keyframe = np.ones(n, dtype=bool)
    if b"stss" in kinds:
        a, b = _one(moov, sa, sb, b"stss")
        (k,) = _read(moov, ">I", a + 4, b)
        sync = _table(moov, a + 8, k, "I", b).astype(np.int64) - 1
        if len(sync) and (sync.min() < 0 or sync.max() >= n):
            return None
        keyframe = np.zeros(n, dtype=bool)
        keyframe[sync] = True
    if n and not keyframe[0]:
        return None  # a seek before the first keyframe fails in FFmpeg: let it say so

    if not _inside(moov, sa, sb, size, file_size) or not _plain_edits(
            moov, ta, tb, int(dts[-1]) if n else 0, scale, movie_scale):
        return None
    return TrackIndex(int(scale), dts, keyframe, size)


def _inside(moov: bytes, sa: int, sb: int, size: np.ndarray, file_size: int) -> bool:
    """Whether every sample lies inside the file (``stsc`` + ``stco``/``co64``)."""
    a, b = _one(moov, sa, sb, b"stsc")
    (runs,) = _read(moov, ">I", a + 4, b)
    stsc = _table(moov, a + 8, 3 * runs, "I", b).reshape(-1, 3).astype(np.int64)
    chunk_box = _find(moov, sa, sb, b"stco") or _find(moov, sa, sb, b"co64")
    if len(chunk_box) != 1 or runs == 0:
        return False
    a, b = chunk_box[0]
    (chunks,) = _read(moov, ">I", a + 4, b)
    wide = _find(moov, sa, sb, b"stco") == []
    offsets = _table(moov, a + 8, chunks, "Q" if wide else "I", b).astype(np.int64)
    first = stsc[:, 0] - 1
    if first[0] != 0 or np.any(np.diff(first) <= 0) or first[-1] >= chunks:
        return False
    per_chunk = np.repeat(stsc[:, 1], np.diff(np.append(first, chunks)))
    if per_chunk.sum() != len(size) or np.any(per_chunk < 0):
        return False
    chunk_of = np.repeat(np.arange(chunks), per_chunk)
    ends = np.cumsum(size)
    starts = ends - size
    chunk_first = np.concatenate([[0], np.cumsum(per_chunk)[:-1]])
    start_in_chunk = starts - starts[np.minimum(chunk_first[chunk_of], len(size) - 1)]
    where = offsets[chunk_of] + start_in_chunk
    return bool(len(size) == 0 or np.all(where + size <= file_size))


def _plain_edits(moov: bytes, ta: int, tb: int, last_dts: int, scale: int,
                 movie_scale: int) -> bool:
    """No edit list, or one edit from media time 0 at rate 1 that reaches more than a
    track tick past the last sample's start (FFmpeg then keeps every sample, its time
    unchanged)."""
    edts = _find(moov, ta, tb, b"edts")
    if not edts:
        return True
    if len(edts) != 1:
        return False
    a, b = _one(moov, edts[0][0], edts[0][1], b"elst")
    version, at = _full(moov, a)
    (entries,) = _read(moov, ">I", at, b)
    if entries != 1:
        return False
    duration, media_time, rate_int, rate_frac = _read(
        moov, ">QqhH" if version == 1 else ">IihH", at + 4, b)
    if media_time != 0 or (rate_int, rate_frac) != (1, 0) or movie_scale <= 0:
        return False
    return bool(duration * scale > (last_dts + 1) * movie_scale)


def read_av1_index(path: Path) -> TrackIndex | None:
    """The first video track's samples of ``path`` when the file is an MP4 whose first
    video track is AV1 and whose packet times FFmpeg takes from the index unchanged
    (module docstring); else None."""
    try:
        with open(path, "rb") as f:
            file_size = f.seek(0, 2)
            f.seek(0)
            moov = _moov(f, file_size)
        if moov is None:
            return None
        (ma, mb), = _find(moov, 0, len(moov), b"mvhd")
        version, at = _full(moov, ma)
        (movie_scale,) = _read(moov, ">I", at + (16 if version == 1 else 8), mb)
        trak = _video_track(moov)
        return None if trak is None else _samples(moov, trak, file_size, movie_scale)
    except (OSError, ValueError, struct.error, _Malformed):
        return None


def span(index: TrackIndex, lo: float, hi: float | None,
         from_timestamp: float) -> tuple[np.ndarray, np.ndarray]:
    """``(pts, key_pts)`` of the samples FFmpeg's demux would list for the span (module
    docstring): ``lo``/``hi`` in seconds, ``hi`` None for the end of the file."""
    tb = 1.0 / index.time_scale
    t = index.dts
    sec = t.astype(np.float64) * tb
    first = 0
    if from_timestamp > 0:
        target = max(0, int(lo / tb))
        keys = np.nonzero(index.keyframe & (t <= target))[0]
        first = int(keys[-1]) if len(keys) else 0
    kept = np.arange(len(t)) >= first
    kept &= index.size > 0
    if hi is not None:
        past = np.nonzero(kept & (sec >= hi + 2.0))[0]
        if len(past):
            kept[past[0]:] = False
    listed = kept & (sec >= lo)
    if hi is not None:
        listed &= sec < hi
    return np.unique(t[listed]), np.unique(t[kept & index.keyframe])
