"""The AV1 track of an MP4 file listed from its index (``sources/mp4_index.py``): the
same frame times, keyframes and time base as FFmpeg's demuxer gives, on the real G1
videos, on a remuxed copy with its index first, and on a file of several episodes read
a span at a time; a file whose index FFmpeg does not take as it stands (an edit list
that shifts or cuts, composition offsets, a cut file, another codec) is left to FFmpeg."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from fixtures_writers import remux, write_video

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


@pytest.mark.realdata
def test_the_real_videos_are_listed_as_ffmpeg_demuxes_them(
        real_data_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    files = sorted((real_data_dir / "videos").rglob("*.mp4"))
    assert len(files) >= 3
    files.append(remux(files[0], tmp_path / "fast.mp4", movflags="faststart"))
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


def _with_stbl_box(src: Path, dst: Path, box: bytes) -> Path:
    """``src`` (index after the media data) with ``box`` added to its sample table:
    only the index's box sizes change, no sample moves."""
    data = bytearray(src.read_bytes())
    stbl, _ = _box(data, STBL)
    end = stbl + struct.unpack_from(">I", data, stbl)[0]
    data[end:end] = box
    for i in range(1, len(STBL) + 1):
        at, size = _box(data, STBL[:i])
        struct.pack_into(">I", data, at, size + len(box))
    dst.write_bytes(bytes(data))
    return dst


def _n_samples(src: Path) -> int:
    index = read_av1_index(src)
    assert index is not None
    return len(index.dts)


def _with_ctts(src: Path, dst: Path, offset: int) -> Path:
    """Every sample but the first given a composition offset."""
    n = _n_samples(src)
    return _with_stbl_box(src, dst, struct.pack(">I4sIIIIII", 32, b"ctts", 0, 2, 1, 0,
                                                n - 1, offset))


def _with_stps(src: Path, dst: Path, sample: int) -> Path:
    """A partial sync sample: FFmpeg flags it as a keyframe too."""
    return _with_stbl_box(src, dst, struct.pack(">I4sIII", 20, b"stps", 0, 1, sample))


def _patched(src: Path, dst: Path, path: list[bytes], at: int, fmt: str, *values: int,
             ) -> Path:
    """``src`` with ``values`` written at ``at`` bytes into the body of the box ``path``."""
    data = bytearray(src.read_bytes())
    pos, _ = _box(data, path)
    struct.pack_into(fmt, data, pos + 8 + at, *values)
    dst.write_bytes(bytes(data))
    return dst


def test_an_index_ffmpeg_reads_otherwise_is_left_to_ffmpeg(
        svt: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plain = _listing(svt, 0.0, None, index=True, monkeypatch=monkeypatch)
    stss = [*STBL, b"stss"]
    altered = {
        "shifted": _patched_edit(svt, tmp_path / "shifted.mp4", media_time=2048),
        "short edit": _patched_edit(svt, tmp_path / "short.mp4", duration_scale=0.5),
        "ctts": _with_ctts(svt, tmp_path / "ctts.mp4", 1024),
        "stps": _with_stps(svt, tmp_path / "stps.mp4", 6),
        # sync samples 1, 11, 21 ... with two swapped: FFmpeg reads them in order only
        "stss out of order": _patched(svt, tmp_path / "stss.mp4", stss, 12, ">II", 21, 11),
        # the chunks' sample description 2 of 1: FFmpeg drops their samples
        "stsc description": _patched(svt, tmp_path / "sdi.mp4", [*STBL, b"stsc"], 16,
                                     ">I", 2),
        # a time scale of 2^31 or more: FFmpeg reads it signed, as invalid
        "mdhd scale": _patched(svt, tmp_path / "scale.mp4",
                               [b"moov", b"trak", b"mdia", b"mdhd"], 12, ">I", 2**31),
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


def test_hostile_boxes_give_none_quickly_and_never_raise(svt: Path, tmp_path: Path) -> None:
    """Counts that would allocate gigabytes, an empty box at the end of ``moov``, a
    handler name that is not UTF-8 (PyAV cannot open such a file): None, at once."""
    stts = [*STBL, b"stts"]
    data = svt.read_bytes()
    moov, _ = _box(data, [b"moov"])
    cases = [
        _patched(svt, tmp_path / "runs.mp4", stts, 4, ">I", 0xFFFFFFFF),
        _patched(svt, tmp_path / "count.mp4", stts, 8, ">I", 0xFFFFFFFF),
        _patched(svt, tmp_path / "sizes.mp4", [*STBL, b"stsz"], 4, ">II", 7, 0xFFFFFFFF),
        _patched(svt, tmp_path / "handler.mp4", [b"moov", b"trak", b"mdia", b"hdlr"], 24,
                 ">B", 0xFF),
    ]
    with_empty = bytearray(data) + struct.pack(">I4s", 8, b"mvhd")  # a box with no body
    struct.pack_into(">I", with_empty, moov, struct.unpack_from(">I", data, moov)[0] + 8)
    (tmp_path / "empty.mp4").write_bytes(bytes(with_empty))
    cases.append(tmp_path / "empty.mp4")
    for path in cases:
        assert read_av1_index(path) is None, path.name
