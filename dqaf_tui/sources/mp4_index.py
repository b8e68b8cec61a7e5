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

FFmpeg's ``mov`` demuxer gives packet ``i`` the time ``pts_i = dts_i`` and the keyframe
flag of ``stss`` when the file has the plain shape an encoder writes for one AV1
stream, and :func:`read_av1_index` answers only for that shape (what LeRobot videos
are); for anything else it returns None and the caller demuxes with FFmpeg as before,
which also words any error. The plain shape:

- the file starts with ``ftyp``, its top-level boxes parse to its end, it holds one
  ``moov`` (at most 64 MiB) and no ``moof`` (not fragmented);
- ``moov`` holds one ``trak``, a ``vide`` track whose one sample entry is ``av01``,
  its data in this file (one self-contained ``dref`` entry); ``mvhd``/``mdhd`` of
  version 0 or 1 with a time scale in ``1 .. 2^31 - 1``; metadata only as text items
  (``udta/meta/ilst``) that decode as UTF-8, as the handler's name must (no cover art,
  which FFmpeg lists as a video stream of its own; nothing PyAV cannot decode, which
  it refuses to open);
- its sample table holds only ``stsd``, ``stts``, ``stss``, ``stsc``, ``stsz``, one of
  ``stco``/``co64``, ``sdtp`` (no composition offsets, partial sync samples or sample
  groups, which change times or keyframes), each once: every ``stts`` delta in ``1 ..
  2^31 - 1``, as many samples in ``stts``, ``stsz`` (a size per sample) and ``stsc``
  (every chunk's description 1), ``stss`` strictly increasing from sample 1, every
  sample inside the file (not a cut copy);
- no edit list, or one edit from media time 0 at rate 1 that reaches more than a tick
  past the last sample's start.

Malformed or hostile boxes give None, never an exception, and nothing is allocated
beyond what the tables' own bytes hold (checked by 4000 random mutations of real and
encoded files' ``moov``: no exception, and every file read here listed as FFmpeg
lists it).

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

#: The most of a ``moov`` box read (a 1-hour 60 fps track's tables are ~2.5 MB).
_MAX_MOOV = 64 << 20
#: The boxes a plain sample table may hold (module docstring).
_PLAIN_STBL = frozenset({b"stsd", b"stts", b"stss", b"stsc", b"stsz", b"stco", b"co64",
                         b"sdtp"})
_MAX_I32 = 2**31 - 1


@dataclass(frozen=True)
class TrackIndex:
    """The video track of an MP4 file: ``dts`` (N,) sample times in units of ``1 /
    time_scale``, increasing; ``keyframe`` (N,) bool; ``size`` (N,) bytes."""

    time_scale: int
    dts: np.ndarray
    keyframe: np.ndarray
    size: np.ndarray


class _NotPlain(Exception):
    """The file is not of the plain shape (module docstring): FFmpeg reads it."""


def _require(ok: bool) -> None:
    if not ok:
        raise _NotPlain


def _boxes(data: bytes, start: int, end: int) -> list[tuple[bytes, int, int]]:
    """``(type, body_start, body_end)`` of the boxes in ``data[start:end]``."""
    out: list[tuple[bytes, int, int]] = []
    pos = start
    while pos + 8 <= end:
        size, kind = struct.unpack_from(">I4s", data, pos)
        head = 8
        if size == 1:
            _require(pos + 16 <= end)
            size, head = struct.unpack_from(">Q", data, pos + 8)[0], 16
        elif size == 0:
            size = end - pos
        _require(head <= size <= end - pos)
        out.append((kind, pos + head, pos + size))
        pos += size
    _require(pos == end)
    return out


def _children(data: bytes, start: int, end: int) -> _Boxes:
    found: _Boxes = {}
    for kind, a, b in _boxes(data, start, end):
        found.setdefault(kind, []).append((a, b))
    return found


def _one(found: _Boxes, kind: bytes) -> tuple[int, int]:
    boxes = found.get(kind, [])
    _require(len(boxes) == 1)
    return boxes[0]


def _read(data: bytes, fmt: str, at: int, end: int) -> tuple[int, ...]:
    """``struct.unpack_from(fmt, data, at)`` of a field that must end by ``end``."""
    _require(at + struct.calcsize(fmt) <= end)
    return struct.unpack_from(fmt, data, at)


def _table(data: bytes, at: int, count: int, fmt: str, end: int) -> np.ndarray:
    """``count`` big-endian ``fmt`` numbers from ``at``, which must end by ``end``."""
    _require(at + struct.calcsize(">" + fmt) * count <= end)
    return np.frombuffer(data, dtype=np.dtype(">" + fmt), count=count, offset=at)


def _full(data: bytes, box: tuple[int, int]) -> tuple[int, int]:
    """A full box's version and the offset of what follows its version and flags."""
    _require(box[0] + 4 <= box[1])
    return data[box[0]], box[0] + 4


def _time_scale(data: bytes, box: tuple[int, int]) -> int:
    """The time scale of an ``mvhd`` or ``mdhd`` box (version 0 or 1)."""
    version, at = _full(data, box)
    _require(version in (0, 1))
    (scale,) = _read(data, ">I", at + (16 if version == 1 else 8), box[1])
    _require(1 <= scale <= _MAX_I32)
    return int(scale)


def _moov(f: BinaryIO, file_size: int) -> bytes:
    """The body of the file's one ``moov`` box."""
    _require(f.read(8)[4:8] == b"ftyp")
    pos, found = 0, None
    while pos < file_size:
        f.seek(pos)
        head = f.read(16)
        _require(len(head) >= 8)
        size, kind = struct.unpack_from(">I4s", head)
        skip = 8
        if size == 1:
            _require(len(head) == 16)
            size, skip = struct.unpack_from(">Q", head, 8)[0], 16
        elif size == 0:
            size = file_size - pos
        _require(skip <= size <= file_size - pos and kind != b"moof")
        if kind == b"moov":
            _require(found is None and size - skip <= _MAX_MOOV)
            f.seek(pos + skip)
            found = f.read(size - skip)
        pos += size
    _require(found is not None)
    assert found is not None
    return found


def _text(raw: bytes) -> None:
    """Text PyAV decodes as UTF-8 (up to a NUL), which must decode: else it cannot open
    the file, and FFmpeg's path says so."""
    try:
        raw.split(b"\0", 1)[0].decode("utf-8")
    except UnicodeDecodeError:
        raise _NotPlain from None


def _plain_metadata(moov: bytes, udta: tuple[int, int]) -> None:
    """The movie's ``udta`` as an encoder writes it: a ``meta`` box of an ``hdlr`` and
    an ``ilst`` whose items are text (``data`` of type 1, UTF-8), so no cover art (a
    video stream to FFmpeg) and nothing PyAV cannot decode."""
    for kind, a, b in _boxes(moov, *udta):
        _require(kind == b"meta")
        _, at = _full(moov, (a, b))
        for child, ca, cb in _boxes(moov, at, b):
            _require(child in (b"hdlr", b"ilst", b"free"))
            if child != b"ilst":
                continue
            for _item, ia, ib in _boxes(moov, ca, cb):
                for data, da, db in _boxes(moov, ia, ib):
                    _require(data == b"data" and da + 8 <= db
                             and _read(moov, ">I", da, db)[0] == 1)
                    _text(moov[da + 8:db])


_Boxes = dict[bytes, list[tuple[int, int]]]


def _track(moov: bytes) -> tuple[int, _Boxes, _Boxes, int]:
    """The movie's time scale, the one ``trak`` box's boxes, its sample table's boxes
    and the track's time scale, for a plain movie."""
    top = _children(moov, 0, len(moov))
    movie_scale = _time_scale(moov, _one(top, b"mvhd"))
    trak = _one(top, b"trak")
    for udta in top.get(b"udta", []):
        _plain_metadata(moov, udta)
    t = _children(moov, *trak)
    mdia = _children(moov, *_one(t, b"mdia"))
    ha, hb = _one(mdia, b"hdlr")
    _require(moov[ha + 8:ha + 12] == b"vide" and ha + 24 <= hb)
    _text(moov[ha + 24:hb])
    scale = _time_scale(moov, _one(mdia, b"mdhd"))
    minf = _children(moov, *_one(mdia, b"minf"))
    da, db = _one(_children(moov, *_one(minf, b"dinf")), b"dref")
    (n_refs,) = _read(moov, ">I", da + 4, db)
    entries = _boxes(moov, da + 8, db)
    _require(n_refs == 1 and len(entries) == 1 and entries[0][0] == b"url "
             and entries[0][1] + 4 <= entries[0][2]
             and moov[entries[0][1] + 3] & 1 == 1)  # self-contained: data in this file
    stbl = _children(moov, *_one(minf, b"stbl"))
    _require(set(stbl) <= _PLAIN_STBL and all(len(v) == 1 for v in stbl.values())
             and (b"stco" in stbl) != (b"co64" in stbl))
    return movie_scale, t, stbl, scale


def _samples(moov: bytes, stbl: _Boxes,
             file_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(dts, keyframe, size)`` of a plain sample table (module docstring)."""
    a, b = _one(stbl, b"stsd")
    (n_entries,) = _read(moov, ">I", a + 4, b)
    entries = _boxes(moov, a + 8, b)
    _require(n_entries == 1 and len(entries) == 1 and entries[0][0] == b"av01")

    a, b = _one(stbl, b"stsz")
    fixed, n = _read(moov, ">II", a + 4, b)
    _require(fixed == 0)  # a size per sample: ``n`` is bounded by the table's bytes
    size = _table(moov, a + 12, n, "I", b).astype(np.int64)

    a, b = _one(stbl, b"stts")
    (runs,) = _read(moov, ">I", a + 4, b)
    tts = _table(moov, a + 8, 2 * runs, "I", b).reshape(-1, 2).astype(np.int64)
    _require(int(tts[:, 0].sum()) == n and bool(np.all(tts[:, 1] >= 1))
             and bool(np.all(tts[:, 1] <= _MAX_I32)))
    dts = np.zeros(n, dtype=np.int64)
    if n:
        np.cumsum(np.repeat(tts[:, 1], tts[:, 0])[:-1], out=dts[1:])

    keyframe = np.ones(n, dtype=bool)
    if b"stss" in stbl:
        a, b = _one(stbl, b"stss")
        (k,) = _read(moov, ">I", a + 4, b)
        sync = _table(moov, a + 8, k, "I", b).astype(np.int64) - 1
        _require(k >= 1 and sync[0] == 0 and int(sync[-1]) < n
                 and bool(np.all(np.diff(sync) > 0)))
        keyframe = np.zeros(n, dtype=bool)
        keyframe[sync] = True
    _require(n == 0 or bool(keyframe[0]))
    _require(_inside(moov, stbl, size, file_size))
    return dts, keyframe, size


def _inside(moov: bytes, stbl: _Boxes, size: np.ndarray,
            file_size: int) -> bool:
    """Whether the chunks hold exactly the samples, every one inside the file."""
    a, b = _one(stbl, b"stsc")
    (runs,) = _read(moov, ">I", a + 4, b)
    stsc = _table(moov, a + 8, 3 * runs, "I", b).reshape(-1, 3).astype(np.int64)
    wide = b"co64" in stbl
    ca, cb = _one(stbl, b"co64" if wide else b"stco")
    (chunks,) = _read(moov, ">I", ca + 4, cb)
    offsets = _table(moov, ca + 8, chunks, "Q" if wide else "I", cb).astype(np.int64)
    if runs == 0 or chunks == 0:
        return len(size) == 0
    first = stsc[:, 0] - 1
    if first[0] != 0 or np.any(np.diff(first) <= 0) or first[-1] >= chunks \
            or np.any(stsc[:, 1] < 1) or np.any(stsc[:, 2] != 1):
        return False
    per_chunk = np.repeat(stsc[:, 1], np.diff(np.append(first, chunks)))
    if int(per_chunk.sum()) != len(size):
        return False
    chunk_of = np.repeat(np.arange(chunks), per_chunk)
    starts = np.cumsum(size) - size
    chunk_first = np.concatenate([[0], np.cumsum(per_chunk)[:-1]])
    where = offsets[chunk_of] + starts - starts[chunk_first[chunk_of]]
    return bool(np.all(where + size <= file_size))


def _plain_edits(moov: bytes, trak: _Boxes, last_dts: int, scale: int,
                 movie_scale: int) -> bool:
    """No edit list, or one edit from media time 0 at rate 1 that reaches more than a
    track tick past the last sample's start (FFmpeg then keeps every sample, its time
    unchanged)."""
    edts = trak.get(b"edts", [])
    if not edts:
        return True
    if len(edts) != 1:
        return False
    box = _one(_children(moov, *edts[0]), b"elst")
    version, at = _full(moov, box)
    if version not in (0, 1):
        return False
    entry = ">QqhH" if version == 1 else ">IihH"
    (entries,) = _read(moov, ">I", at, box[1])
    if entries != 1 or at + 4 + struct.calcsize(entry) != box[1]:
        return False  # FFmpeg counts the entries the box holds, not the header's count
    duration, media_time, rate_int, rate_frac = _read(moov, entry, at + 4, box[1])
    return (media_time == 0 and (rate_int, rate_frac) == (1, 0) and duration < 2**62
            and duration * scale > (last_dts + 1) * movie_scale)


def read_av1_index(path: Path) -> TrackIndex | None:
    """The video track's samples of ``path`` when the file is an MP4 of the plain shape
    (module docstring), whose packet times FFmpeg takes from the index unchanged; else
    None."""
    try:
        with open(path, "rb") as f:
            file_size = f.seek(0, 2)
            f.seek(0)
            moov = _moov(f, file_size)
        movie_scale, trak, stbl, scale = _track(moov)
        dts, keyframe, size = _samples(moov, stbl, file_size)
        if not _plain_edits(moov, trak, int(dts[-1]) if len(dts) else 0, scale,
                            movie_scale):
            return None
        return TrackIndex(scale, dts, keyframe, size)
    except (OSError, ValueError, struct.error, MemoryError, _NotPlain):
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
