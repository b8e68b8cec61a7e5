"""Reading LeRobot episodes ahead (``read_soon``, ``EpisodeHandle.load_soon``), their
videos' first frames decoded on another thread meanwhile: the same episodes, warnings
in the same order and the same errors as reading them one at a time, and the same
reports from a batch (``batch.chunks``), with intact, broken and missing videos."""

from __future__ import annotations

import shutil
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import av
import numpy as np
import pytest
from fixtures_writers import VIDEO_KEY, cut_media_data, synthetic_episode, write_lerobot

from dqaf_tui.batch.chunks import assess_chunk, sequential, start_chunk
from dqaf_tui.episode import Episode
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.session import Session
from dqaf_tui.sources import lerobot, video
from dqaf_tui.sources.detect import discover
from dqaf_tui.sources.lerobot import LeRobotDataset


def _video_file(root: Path, index: int) -> Path:
    return root / f"videos/chunk-000/{VIDEO_KEY}/episode_{index:06d}.mp4"


def _spoil_first_frame(path: Path) -> None:
    """Noise over the first packet's data: the file opens and demuxes, and its first
    frame does not decode (the check that runs on the pool)."""
    with av.open(str(path)) as c:
        first = next(p for p in c.demux(c.streams.video[0]) if p.size)
        pos, size = int(first.pos), int(first.size)
    data = bytearray(path.read_bytes())
    data[pos + 8:pos + size] = bytes((i * 151 + 7) % 256 for i in range(size - 8))
    path.write_bytes(bytes(data))


def _dataset(tmp_path: Path) -> Path:
    """Eight episodes: videos intact (0, 2, 6), garbage (1), whose first frame does not
    decode (3), frameless (4), missing (5, 7 has none at all); episode 7's rows are gone
    too."""
    eps = [synthetic_episode(n=40 + 3 * i, seed=i) for i in range(8)]
    root = write_lerobot(tmp_path / "ds", eps, video_episodes=range(7))
    _video_file(root, 1).write_bytes(b"\x00not a video\x01" * 100)
    _spoil_first_frame(_video_file(root, 3))
    cut_media_data(_video_file(root, 4))
    _video_file(root, 5).unlink()
    (root / "data/chunk-000/episode_000007.parquet").unlink()
    return root


def _summary(ep: Episode) -> dict[str, Any]:
    return {"id": ep.id, "warnings": list(ep.warnings), "cameras": sorted(ep.frames),
            "frames": {k: (v.pts.tolist(), v.key_pts.tolist() if v.key_pts is not None
                           else None) for k, v in ep.frames.items()},
            "t": ep.t.tolist(), "state": np.nan_to_num(ep.state).tolist(),
            "command": np.nan_to_num(ep.command, nan=-9).tolist()}


def _outcome(load: Any) -> Any:
    try:
        return _summary(load())
    except EpisodeReadError as e:
        return f"EpisodeReadError: {e}"


def test_reading_ahead_gives_the_episodes_of_reading_one_at_a_time(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    ds = LeRobotDataset(root)
    alone = [_outcome(h.load) for h in ds]
    with ThreadPoolExecutor(1) as pool:
        finishers = []
        for h in ds:
            try:
                finishers.append(h.load_soon(pool))
            except EpisodeReadError as e:
                finishers.append(lambda e=e: (_ for _ in ()).throw(e))
        ahead = [_outcome(f) for f in finishers]
    assert ahead == alone
    warned = {o["id"]: o["warnings"] for o in alone if isinstance(o, dict)}
    assert [o["cameras"] for o in alone[:7]] == [["cam_high"], [], ["cam_high"], [], [],
                                                 [], ["cam_high"]]
    for i in (1, 4):
        assert any(w.startswith(f"video {VIDEO_KEY} of episode {i} cannot be decoded")
                   for w in warned[f"episode_{i:06d}"])
    assert any(w.startswith(f"video {VIDEO_KEY} of episode 3 cannot be decoded (does not "
                            "decode") for w in warned["episode_000003"])
    assert f"video {VIDEO_KEY} missing for episode 5: telemetry only" in \
        warned["episode_000005"]
    assert alone[7] == ("EpisodeReadError: " + str(root / "data/chunk-000/episode_000007"
                        ".parquet") + ": data file of episode 7 is missing")


def test_first_frames_are_decoded_on_the_pool_and_the_caller_waits(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    root = _dataset(tmp_path)
    where: list[tuple[str, str]] = []
    decode, read = video.check_decodes, lerobot.read_columns

    def watched_decode(frames: video.VideoFrames) -> video.VideoFrames:
        where.append(("decode", threading.current_thread().name))
        return decode(frames)

    def watched_read(*args: Any, **kwargs: Any) -> Any:
        where.append(("read", threading.current_thread().name))
        return read(*args, **kwargs)

    monkeypatch.setattr(lerobot, "check_decodes", watched_decode)
    monkeypatch.setattr(lerobot, "read_columns", watched_read)
    ds = LeRobotDataset(root)
    with ThreadPoolExecutor(1, thread_name_prefix="checks") as pool:
        ep = ds.episode(0).load_soon(pool)()
    here = threading.current_thread().name
    assert where[0] == ("read", here) and where[1][0] == "decode"
    assert where[1][1].startswith("checks")
    assert ep.frames["cam_high"].read(3) is not None
    where.clear()
    ds.episode(2).load()
    assert where == [("read", here), ("decode", here)]


def _untimed(results: list[Any]) -> list[dict[str, Any]]:
    out = []
    for r in results:
        d = r.model_dump(mode="json")
        d.get("provenance", {}).pop("timings_ms", None)
        out.append(d)
    return out


def test_a_chunk_read_ahead_gives_the_same_reports(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    raw = tmp_path / "raw"
    shutil.copytree(Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"
                    / "episode_0001", raw / "episode_0001")
    session = Session()
    handles = discover(root) + discover(raw)
    plain = _untimed(assess_chunk(session, handles))
    with ThreadPoolExecutor(1) as pool:
        ahead = _untimed(assess_chunk(session, handles, start_chunk(handles, pool)))
    assert ahead == plain
    assert [("error" in r) for r in plain] == [False] * 7 + [True, False]
    assert _untimed(list(sequential(session, handles))) == plain


def test_the_batch_leaves_no_thread_behind(tmp_path: Path) -> None:
    root = _dataset(tmp_path)
    session = Session()
    results = list(sequential(session, discover(root)))
    assert len(results) == 8
    assert not [t for t in threading.enumerate() if t.name.startswith("dqaf-read-ahead")]
    stopped = sequential(session, discover(root))
    next(stopped)
    stopped.close()  # stopped early, as by an interrupt
    assert not [t for t in threading.enumerate() if t.name.startswith("dqaf-read-ahead")]
