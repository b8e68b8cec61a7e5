"""The episode fingerprint on real folders and files: stable, cheap, read-only."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from dqaf_tui.fingerprint import fingerprint


def make_episode(folder: Path, frames: int = 3) -> Path:
    (folder / "colors").mkdir(parents=True)
    (folder / "data.json").write_text('{"info": {}, "data": [')
    for i in range(frames):
        (folder / "colors" / f"{i:06d}_color_0.jpg").write_bytes(b"\xff\xd8" + bytes(100))
    return folder


def snapshot(folder: Path) -> list[tuple[str, int, int]]:
    return sorted((str(p.relative_to(folder)), p.stat().st_size, p.stat().st_mtime_ns)
                  for p in folder.rglob("*"))


def test_fingerprint_of_a_folder_is_stable_and_reads_only(tmp_path: Path) -> None:
    episode = make_episode(tmp_path / "episode_0001")
    before = snapshot(episode)
    first = fingerprint(episode)
    assert first.startswith("fp1:") and fingerprint(episode) == first
    assert snapshot(episode) == before
    shutil.copytree(episode, tmp_path / "copy")      # copy2: times kept
    assert fingerprint(tmp_path / "copy") == first     # where it lies does not count


def test_fingerprint_of_a_folder_follows_data_json_and_images(tmp_path: Path) -> None:
    episode = make_episode(tmp_path / "episode_0001")
    seen = {fingerprint(episode)}
    with open(episode / "data.json", "a") as handle:
        handle.write("{}")
    seen.add(fingerprint(episode))
    (episode / "colors" / "000003_color_0.jpg").write_bytes(b"x")
    seen.add(fingerprint(episode))
    image = episode / "colors" / "000000_color_0.jpg"
    os.utime(image, ns=(image.stat().st_atime_ns, image.stat().st_mtime_ns + 10**9))
    seen.add(fingerprint(episode))
    (episode / "depths").mkdir()     # outside what it covers
    seen.add(fingerprint(episode))
    assert len(seen) == 4


def test_fingerprint_of_a_file_covers_size_time_and_edges(tmp_path: Path) -> None:
    path = tmp_path / "episode.mcap"
    path.write_bytes(bytes(300_000))
    times = (path.stat().st_atime_ns, path.stat().st_mtime_ns)
    first = fingerprint(path)

    def poke(offset: int) -> str:
        data = bytearray(bytes(300_000))
        data[offset] = 1
        path.write_bytes(bytes(data))
        os.utime(path, ns=times)      # same size, same time: only the bytes differ
        return fingerprint(path)

    assert poke(10) != first and poke(299_990) != first
    assert poke(150_000) == first     # the middle is not read: that is what cheap means
    with open(path, "ab") as handle:
        handle.write(b"more")
    assert fingerprint(path) != first


def test_fingerprint_of_another_folder_and_a_missing_path(tmp_path: Path) -> None:
    folder = tmp_path / "dataset"
    folder.mkdir()
    first = fingerprint(folder)
    (folder / ".dqaf").mkdir()
    assert fingerprint(folder) == first
    (folder / "meta.json").write_text("{}")
    assert fingerprint(folder) != first
    with pytest.raises(FileNotFoundError):
        fingerprint(tmp_path / "nothing")
