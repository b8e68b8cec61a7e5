"""The AV1 track of an MP4 file listed from its index (``sources/mp4_index.py``): the
same frame times, keyframes and time base as FFmpeg's demuxer gives, on the real G1
videos, on a remuxed copy with its index first, and on a file of several episodes read
a span at a time; a file whose index FFmpeg does not take as it stands (an edit list
that shifts or cuts, composition offsets, a cut file, another codec) is left to FFmpeg."""

from __future__ import annotations

import struct
from pathlib import Path

import av
import numpy as np
import pytest
from fixtures_writers import write_video

from dqaf_tui.sources import video
from dqaf_tui.sources.mp4_index import read_av1_index
from dqaf_tui.sources.video import VideoFrames, VideoProbeError

SPANS = [(0.0, None), (0.0, 5.0), (2.0, 7.5), (3.3, None), (0.0, 13.1), (12.0, 20.0),
         (0.9, 1.0), (1.0 / 30, 2.0)]


def _listing(path: Path, lo: float, hi: float | None, *, index: bool,
             monkeypatch: pytest.MonkeyPatch) -> tuple[object, ...]:
    """What ``demux_video`` gives for the span, with or without the index."""
    with monkeypatch.context() as m:
        if not index:
            m.setattr(video, "read_av1_index", lambda _path: None)
        try:
            got: VideoFrames = video.demux_video(path, "cam", lo, hi, 30.0)
        except VideoProbeError as e:
            return ("error", str(e))
    assert got.key_pts is not None
    return (got.pts.tolist(), got.key_pts.tolist(), got.time_base, got.from_timestamp)


def _same_as_ffmpeg(path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert read_av1_index(path) is not None, path.name
    for lo, hi in SPANS:
        fast = _listing(path, lo, hi, index=True, monkeypatch=monkeypatch)
        assert fast == _listing(path, lo, hi, index=False, monkeypatch=monkeypatch), \
            (path.name, lo, hi)


def _remux(src: Path, dst: Path, **options: str) -> Path:
    with av.open(str(src)) as i, av.open(str(dst), "w", options=options) as o:
        ist = i.streams.video[0]
        ost = o.add_stream_from_template(ist, opaque=True)
        for packet in i.demux(ist):
            if packet.dts is not None:
                packet.stream = ost
                o.mux(packet)
    return dst


@pytest.mark.realdata
def test_the_real_videos_are_listed_as_ffmpeg_demuxes_them(
        real_data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    files = sorted((real_data_dir / "videos").rglob("*.mp4"))
    assert len(files) >= 3
    files.append(_remux(files[0], tmp_path / "fast.mp4", movflags="faststart"))
    for path in files:
        _same_as_ffmpeg(path, monkeypatch)
    index = read_av1_index(files[0])
    assert index is not None
    assert (len(index.dts), int(index.keyframe.sum()), index.time_scale) == (393, 197, 15360)


@pytest.fixture(scope="module")
def svt(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three 'episodes' of 40 frames in one AV1 file, a keyframe every 10 frames (the
    layout of a LeRobot v3.0 video file, read a span at a time)."""
    return write_video(tmp_path_factory.mktemp("svt") / "file.mp4", list(range(120)),
                       codec="libsvtav1", gop=10)


def test_a_file_of_several_episodes_is_listed_span_by_span(
        svt: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _same_as_ffmpeg(svt, monkeypatch)
    for k in range(3):
        lo, hi = 40 * k / 30, 40 * (k + 1) / 30
        listed = _listing(svt, lo, hi, index=True, monkeypatch=monkeypatch)
        assert listed == _listing(svt, lo, hi, index=False, monkeypatch=monkeypatch)
        assert len(listed[0]) == 40  # type: ignore[arg-type]


def _box(data: bytes | bytearray, path: list[bytes]) -> tuple[int, int]:
    """(start, size) of the box reached by ``path`` of types (the first of each)."""
    pos, end = 0, len(data)
    for i, kind in enumerate(path):
        while pos < end:
            size, k = struct.unpack_from(">I4s", data, pos)
            if k == kind:
                break
            pos += size
        else:
            raise AssertionError(kind)
        if i < len(path) - 1:
            end, pos = pos + size, pos + 8
    return pos, size


STBL = [b"moov", b"trak", b"mdia", b"minf", b"stbl"]
ELST = [b"moov", b"trak", b"edts", b"elst"]


def _patched_edit(src: Path, dst: Path, *, media_time: int | None = None,
                  duration_scale: float = 1.0) -> Path:
    data = bytearray(src.read_bytes())
    at, _ = _box(data, ELST)
    duration, media = struct.unpack_from(">Ii", data, at + 16)
    struct.pack_into(">Ii", data, at + 16, int(duration * duration_scale),
                     media if media_time is None else media_time)
    dst.write_bytes(bytes(data))
    return dst


def _with_ctts(src: Path, dst: Path, offset: int) -> Path:
    """``src`` (index after the media data) with a ``ctts`` box giving every sample but
    the first a composition offset: only the index's box sizes change, no sample moves."""
    data = bytearray(src.read_bytes())
    stbl, _ = _box(data, STBL)
    n = int(np.asarray(read_av1_index(src).dts).size)  # type: ignore[union-attr]
    ctts = struct.pack(">I4sIIIIII", 32, b"ctts", 0, 2, 1, 0, n - 1, offset)
    end = stbl + struct.unpack_from(">I", data, stbl)[0]
    data[end:end] = ctts
    for i in range(1, len(STBL) + 1):
        at, size = _box(data, STBL[:i])
        struct.pack_into(">I", data, at, size + len(ctts))
    dst.write_bytes(bytes(data))
    return dst


def test_an_index_ffmpeg_reads_otherwise_is_left_to_ffmpeg(
        svt: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plain = _listing(svt, 0.0, None, index=True, monkeypatch=monkeypatch)
    altered = {
        "shifted": _patched_edit(svt, tmp_path / "shifted.mp4", media_time=2048),
        "short edit": _patched_edit(svt, tmp_path / "short.mp4", duration_scale=0.5),
        "ctts": _with_ctts(svt, tmp_path / "ctts.mp4", 1024),
    }
    for name, path in altered.items():
        assert read_av1_index(path) is None, name
        by_ffmpeg = _listing(path, 0.0, None, index=False, monkeypatch=monkeypatch)
        assert by_ffmpeg != plain, name  # the index alone would have listed it wrong
        assert _listing(path, 0.0, None, index=True, monkeypatch=monkeypatch) == by_ffmpeg


def test_cut_files_other_codecs_and_garbage_are_left_to_ffmpeg(tmp_path: Path) -> None:
    faststart = write_video(tmp_path / "fast.mp4", list(range(60)), codec="libsvtav1",
                            gop=10, faststart=True)
    assert read_av1_index(faststart) is not None
    half = tmp_path / "half.mp4"  # the index is whole, half of its samples are not
    half.write_bytes(faststart.read_bytes()[:faststart.stat().st_size // 2])
    moov_cut = tmp_path / "moov_cut.mp4"
    svt_end = write_video(tmp_path / "end.mp4", list(range(60)), codec="libsvtav1", gop=10)
    moov_cut.write_bytes(svt_end.read_bytes()[:-40])
    h264 = write_video(tmp_path / "h264.mp4", list(range(30)))
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"\x00not a video\x01" * 100)
    for path in (half, moov_cut, h264, garbage, tmp_path / "missing.mp4"):
        assert read_av1_index(path) is None, path.name
