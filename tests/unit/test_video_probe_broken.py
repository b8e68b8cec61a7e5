"""The video probe on broken files: real AV1 videos of the G1 dataset and H.264 ones
written here, cut and overwritten where a copy or a disk goes wrong. Each is refused (or
shortened) with the message it had when the probe decoded on the decoder's own threads
and demuxed with FFmpeg's parsers; the AV1 decoder (dav1d) now probes on one thread and
starts none, and AV1 in MP4 is listed without the parser, to the same frames."""

from __future__ import annotations

import os
import random
import shutil
from pathlib import Path
from typing import Any

import av
import numpy as np
import pytest
from fixtures_writers import cut_media_data, remux, write_video

from dqaf_tui.sources.lerobot import LeRobotDataset
from dqaf_tui.sources.video import VideoProbeError, probe_video

VIDEO = "videos/chunk-000/observation.images.cam_high/episode_000001.mp4"
INVALID = "[Errno 1094995529] Invalid data found when processing input"


def _packets(path: Path, k: int) -> list[tuple[int, int]]:
    """(byte offset, size) of the first ``k`` video packets of ``path``."""
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        return [(int(p.pos), int(p.size)) for _, p in zip(range(k), c.demux(stream),
                                                          strict=False) if p.size]


def _overwrite(src: Path, dst: Path, start: int, stop: int, zeros: bool = False) -> Path:
    data = bytearray(src.read_bytes())
    rnd = random.Random(0)
    data[start:stop] = bytes(stop - start) if zeros else bytes(
        rnd.randrange(256) for _ in range(stop - start))
    dst.write_bytes(bytes(data))
    return dst


def _cut(src: Path, dst: Path, size: int) -> Path:
    dst.write_bytes(src.read_bytes()[:size])
    return dst


def _probe(path: Path) -> str:
    try:
        v = probe_video(path, "cam_high", fps=30.0)
    except VideoProbeError as e:
        return f"error: {e}"
    assert v.key_pts is not None
    return f"{len(v)} frames, {len(v.key_pts)} keyframes"


def _reference_decode(path: Path) -> str:
    """What the probe's decode said before it chose its threads: the first frame
    decoded with FFmpeg's threads (``AUTO``), as the read path still decodes."""
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        stream.thread_type = "AUTO"
        try:
            for _ in c.decode(stream):
                return "decodes"
        except Exception as e:
            return f"error: does not decode ({e})"
    return "error: opened but no frame decodes"


@pytest.fixture(scope="module")
def av1(real_data_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real AV1 episode video remuxed with its index first (``faststart``), so that a
    cut file still opens, as a half-copied one does."""
    return remux(real_data_dir / VIDEO, tmp_path_factory.mktemp("av1") / "fast.mp4",
                 movflags="faststart")


@pytest.mark.realdata
def test_real_av1_broken_files_keep_their_messages(av1: Path, tmp_path: Path) -> None:
    (p0, s0), (p1, _s1) = _packets(av1, 2)
    assert _probe(av1) == "393 frames, 197 keyframes"
    cases = {
        _cut(av1, tmp_path / "half.mp4", av1.stat().st_size // 2): "193 frames, 97 keyframes",
        _cut(av1, tmp_path / "after_first.mp4", p1): "1 frames, 1 keyframes",
        _cut(av1, tmp_path / "inside_first.mp4", p0 + s0 // 2):
            f"error: does not decode ({INVALID}: 'avcodec_send_packet()')",
        _overwrite(av1, tmp_path / "key_noise.mp4", p0 + 8, p0 + s0):
            f"error: does not decode ({INVALID}: 'avcodec_send_packet()')",
        _overwrite(av1, tmp_path / "key_zeros.mp4", p0, p0 + s0, zeros=True):
            f"error: does not decode ({INVALID}: 'avcodec_send_packet()')",
    }
    for path, expected in cases.items():
        assert _probe(path) == expected, path.name
        if expected.startswith("error"):
            assert _reference_decode(path) == expected, path.name


@pytest.mark.realdata
def test_real_av1_moov_at_the_end_cut_does_not_open(real_data_dir: Path,
                                                    tmp_path: Path) -> None:
    src = real_data_dir / VIDEO
    cut = _cut(src, tmp_path / "cut.mp4", src.stat().st_size // 2)
    assert _probe(cut) == f"error: cannot be opened ({INVALID}: '{cut}')"


@pytest.mark.realdata
def test_a_broken_av1_video_in_a_dataset_is_the_same_warning(real_data_dir: Path,
                                                             av1: Path,
                                                             tmp_path: Path) -> None:
    root = tmp_path / "ds"
    shutil.copytree(real_data_dir, root, symlinks=True)
    target = root / VIDEO
    target.chmod(0o644)
    (p0, s0), = _packets(av1, 1)
    target.write_bytes(_overwrite(av1, tmp_path / "noise.mp4", p0 + 8, p0 + s0).read_bytes())
    ep = LeRobotDataset(root).episode(1).load()
    assert ep.frames == {}
    assert ("video observation.images.cam_high of episode 1 cannot be decoded (does not "
            f"decode ({INVALID}: 'avcodec_send_packet()')): telemetry only") in ep.warnings
    assert "cam_high" in LeRobotDataset(root).episode(2).load().frames


def test_h264_broken_files_keep_their_messages(tmp_path: Path) -> None:
    good = write_video(tmp_path / "h264.mp4", list(range(37)), faststart=True)
    assert _probe(good) == "37 frames, 8 keyframes"
    (p0, s0), (p1, _s1) = _packets(good, 2)
    decode_stage = [_cut(good, tmp_path / "half.mp4", good.stat().st_size // 2),
                    _cut(good, tmp_path / "inside_first.mp4", p0 + s0 // 2),
                    _overwrite(good, tmp_path / "key_noise.mp4", p0 + 8, p0 + s0)]
    for path in decode_stage:  # FFmpeg's frame threads name the call that failed
        expected = _reference_decode(path)
        assert expected.startswith("error: does not decode (" + INVALID), path.name
        assert _probe(path) == expected, path.name
    assert _probe(_cut(good, tmp_path / "after_first.mp4", p1)) == "1 frames, 1 keyframes"
    no_data = cut_media_data(shutil.copy(good, tmp_path / "no_mdat.mp4"))
    assert _probe(no_data) == "error: opened but holds no frames in the episode's span"
    assert _probe(_cut(good, tmp_path / "head.mp4", 300)) == "error: holds no video stream"
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"\x00not a video\x01" * 100)
    assert _probe(garbage) == f"error: cannot be opened ({INVALID}: '{garbage}')"


def test_audio_only_file_holds_no_video_stream(tmp_path: Path) -> None:
    path = tmp_path / "audio.mp4"
    with av.open(str(path), "w") as out:
        stream: Any = out.add_stream("aac", rate=16000)
        for k in range(5):
            frame = av.AudioFrame.from_ndarray(np.zeros((1, 1024), dtype=np.float32),
                                               format="fltp", layout="mono")
            frame.sample_rate, frame.pts = 16000, k * 1024
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
    assert _probe(path) == "error: holds no video stream"


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


@pytest.mark.realdata
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_the_av1_probe_starts_no_decoder_thread(real_data_dir: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    from dqaf_tui.sources import video

    seen: list[int] = []
    decode = video.VideoFrames._decode

    def counted(self: video.VideoFrames, target: int) -> Any:
        frame = decode(self, target)
        seen.append(_threads())  # the decoder is still open here
        return frame

    monkeypatch.setattr(video.VideoFrames, "_decode", counted)
    before = _threads()
    probe_video(real_data_dir / VIDEO, "cam_high", fps=30.0)
    assert seen == [before]
    if len(os.sched_getaffinity(0)) > 1:  # dav1d's own threads: one per CPU
        cam = LeRobotDataset(real_data_dir).episode(1).load().frames["cam_high"]
        assert cam.read(5) is not None  # the read path keeps them
        assert seen[-1] > before
        cam.close()


def _parsed_packets(path: Path) -> tuple[list[int], list[int]]:
    """Frame and keyframe times of ``path`` demuxed as FFmpeg opens it by default (its
    AV1 parser on): what the probe listed before it skipped that parser."""
    with av.open(str(path)) as c:
        stream = c.streams.video[0]
        pts, keys = set(), set()
        try:
            for p in c.demux(stream):
                if p.pts is None or p.size == 0:
                    continue
                pts.add(int(p.pts))
                if p.is_keyframe:
                    keys.add(int(p.pts))
        except Exception:
            pass
    return sorted(pts), sorted(keys)


@pytest.mark.realdata
def test_av1_in_mp4_is_listed_without_the_parser_with_the_same_frames(
        real_data_dir: Path, av1: Path, tmp_path: Path) -> None:
    from dqaf_tui.sources.video import _av1_in_mp4, demux_video

    (p0, s0), (p1, _s1) = _packets(av1, 2)
    files = [*sorted((real_data_dir / "videos").rglob("*.mp4")), av1,
             _cut(av1, tmp_path / "half.mp4", av1.stat().st_size // 2),
             _cut(av1, tmp_path / "after_first.mp4", p1),
             _overwrite(av1, tmp_path / "key_noise.mp4", p0 + 8, p0 + s0)]
    for path in files:
        fast = _av1_in_mp4(path)
        assert fast is not None, path.name  # the parser is skipped for these
        fast.close()
        got = demux_video(path, "cam_high", fps=30.0)
        assert got.key_pts is not None
        assert (got.pts.tolist(), got.key_pts.tolist()) == _parsed_packets(path), path.name
    h264 = write_video(tmp_path / "h264.mp4", list(range(37)), faststart=True)
    assert _av1_in_mp4(h264) is None
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"\x00not a video\x01" * 100)
    assert _av1_in_mp4(garbage) is None
