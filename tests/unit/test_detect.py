"""discover(): every kind of PATH, search order, errors; one episode in three formats."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fixtures_writers import (
    G1_INSPIRE,
    synthetic_episode,
    write_lerobot,
    write_mcap,
    write_xr_episode,
)

from dqaf_tui.episode import SourceFormat
from dqaf_tui.errors import DqafError, EpisodeReadError
from dqaf_tui.sources.detect import EpisodeHandle, NoEpisodesFound, discover, natural_key

NAMES = list(G1_INSPIRE.joint_names)


def xr(folder: Path, seed: int = 0, n: int = 8) -> Path:
    return write_xr_episode(folder, synthetic_episode(n=n, seed=seed))


def rel(handles: list[EpisodeHandle], root: Path) -> list[str]:
    return [str(h.path.relative_to(root)) for h in handles]


def test_one_episode_folder_or_its_data_json(tmp_path: Path) -> None:
    folder = xr(tmp_path / "pick cube" / "episode_0007")
    for target in (folder, folder / "data.json"):
        (h,) = discover(target)
        assert (h.id, h.path, h.format) == ("episode_0007", folder, SourceFormat.UNITREE_JSON)
        assert h.load().n_frames == 8


def test_folder_tree_in_natural_order_skipping_hidden_folders(tmp_path: Path) -> None:
    for name in ("task_a/episode_10", "task_a/episode_2", "task_a/episode_1",
                 "task_b/day 2/session/episode_0001", ".dqaf/episode_0099",
                 "task_a/.trash/episode_0003"):
        xr(tmp_path / name)
    (tmp_path / "task_a" / "notes.txt").write_text("not an episode")
    found = discover(tmp_path)
    assert rel(found, tmp_path) == ["task_a/episode_1", "task_a/episode_2", "task_a/episode_10",
                                    "task_b/day 2/session/episode_0001"]
    assert all(h.format is SourceFormat.UNITREE_JSON for h in found)


def test_symbolic_link_loops_end_and_find_each_episode_once(tmp_path: Path) -> None:
    xr(tmp_path / "a" / "episode_0001")
    os.symlink(tmp_path, tmp_path / "a" / "back_to_root")
    os.symlink(tmp_path / "a", tmp_path / "alias_of_a")
    found = discover(tmp_path)
    assert [h.id for h in found] == ["episode_0001"]


def test_lerobot_root_gives_every_episode(tmp_path: Path) -> None:
    eps = [synthetic_episode(n=10 + i, seed=i) for i in range(3)]
    root = write_lerobot(tmp_path / "ds", eps)
    found = discover(root)
    assert [(h.id, h.format) for h in found] == [
        (f"episode_{i:06d}", SourceFormat.LEROBOT) for i in range(3)]
    assert [h.load().n_frames for h in found] == [10, 11, 12]
    assert [h.id for h in discover(tmp_path)] == [h.id for h in found]  # found from above


def test_mcap_file_and_folder_of_mcap_files(tmp_path: Path) -> None:
    for name in ("run10.mcap", "run9.mcap", "sub/run1.MCAP"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        write_mcap(tmp_path / name, synthetic_episode(n=5), NAMES)
    (h,) = discover(tmp_path / "run9.mcap")
    assert (h.id, h.format) == ("run9", SourceFormat.MCAP)
    assert h.load().n_frames == 5
    assert rel(discover(tmp_path), tmp_path) == ["run9.mcap", "run10.mcap", "sub/run1.MCAP"]


def test_mixed_tree(tmp_path: Path) -> None:
    xr(tmp_path / "b_xr" / "episode_0001")
    write_lerobot(tmp_path / "a_lerobot", [synthetic_episode(n=6)])
    write_mcap(tmp_path / "c.mcap", synthetic_episode(n=5), NAMES)
    assert [(h.format, h.id) for h in discover(tmp_path)] == [
        (SourceFormat.LEROBOT, "episode_000000"), (SourceFormat.UNITREE_JSON, "episode_0001"),
        (SourceFormat.MCAP, "c")]


def test_nothing_found_says_what_was_looked_for(tmp_path: Path) -> None:
    (tmp_path / "empty" / "colors").mkdir(parents=True)
    (tmp_path / "empty" / "x.parquet").write_bytes(b"")
    with pytest.raises(NoEpisodesFound) as err:
        discover(tmp_path / "empty")
    assert isinstance(err.value, DqafError)
    assert str(err.value) == ("no data.json episode folders, no LeRobot dataset "
                              f"(meta/info.json), no .mcap files under {tmp_path / 'empty'}")
    with pytest.raises(NoEpisodesFound, match="no such file or folder"):
        discover(tmp_path / "missing")
    with pytest.raises(NoEpisodesFound, match="not an episode"):
        discover(tmp_path / "empty" / "x.parquet")


def test_unreadable_episodes_fail_on_load_with_a_read_error(tmp_path: Path) -> None:
    (tmp_path / "broken.mcap").write_bytes(b"garbage")
    (tmp_path / "ds" / "meta").mkdir(parents=True)
    (tmp_path / "ds" / "meta" / "info.json").write_text("{")
    xr(tmp_path / "ok" / "episode_0001")
    found = discover(tmp_path)
    assert [h.id for h in found] == ["broken", "ds", "episode_0001"]
    for h in found[:2]:
        with pytest.raises(EpisodeReadError):
            h.load()
    assert found[2].load().n_frames == 8


def test_a_data_json_that_is_a_folder_is_an_episode_that_says_so(tmp_path: Path) -> None:
    (tmp_path / "odd" / "data.json").mkdir(parents=True)
    xr(tmp_path / "odd" / "data.json" / "inner")  # not searched: odd is the episode
    xr(tmp_path / "ok")
    found = discover(tmp_path)
    assert rel(found, tmp_path) == ["odd", "ok"]
    with pytest.raises(EpisodeReadError) as err:
        found[0].load()
    assert str(err.value) == f"{tmp_path / 'odd' / 'data.json'}: is a directory, not a file"


def test_robot_hint_reaches_the_readers(tmp_path: Path) -> None:
    xr(tmp_path / "episode_0001")
    assert discover(tmp_path / "episode_0001", robot_hint="g1_brainco")[0].load().robot.name \
        == "g1_brainco"


def test_natural_key() -> None:
    names = ["ep10", "ep9", "Ep1", "ep1b", "ep01a"]
    assert sorted(names, key=natural_key) == ["Ep1", "ep01a", "ep1b", "ep9", "ep10"]


def test_importing_detect_loads_no_heavy_library() -> None:
    code = ("import sys, dqaf_tui.sources.detect; print(sorted(m for m in "
            "('pyarrow', 'av', 'mcap', 'mcap_ros2', 'cv2') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_one_episode_in_three_formats_reads_the_same(tmp_path: Path) -> None:
    """The same recording as an xr_teleoperate folder, a LeRobot dataset and an MCAP
    file gives the same Episode arrays (to float32 where LeRobot stores float32)."""
    src = synthetic_episode(n=75, seed=11, task="Pick up the yellow bottle on the table.")
    xr(tmp_path / "xr" / "episode_0001")  # a different episode, to make ordering matter
    write_xr_episode(tmp_path / "xr" / "episode_0002", src)
    write_lerobot(tmp_path / "lerobot", [synthetic_episode(n=9), src])
    write_mcap(tmp_path / "mcap" / "episode_0002.mcap", src, NAMES)
    by_format = {}
    for sub, fmt in (("xr", SourceFormat.UNITREE_JSON), ("lerobot", SourceFormat.LEROBOT),
                     ("mcap", SourceFormat.MCAP)):
        handles = discover(tmp_path / sub)
        assert all(h.format is fmt for h in handles)
        by_format[fmt] = handles[-1].load()
    a, b, c = (by_format[f] for f in (SourceFormat.UNITREE_JSON, SourceFormat.LEROBOT,
                                      SourceFormat.MCAP))
    for ep in (a, b, c):
        assert ep.robot.name == "g1_inspire" and ep.robot == G1_INSPIRE
        assert ep.n_frames == src.n and ep.fps == 30.0
        assert ep.state.shape == ep.command.shape == (src.n, G1_INSPIRE.dim)
    np.testing.assert_array_equal(a.state, c.state)
    np.testing.assert_array_equal(a.command, c.command)
    np.testing.assert_allclose(a.t, c.t, rtol=0, atol=1e-9)
    f32 = np.float32
    np.testing.assert_array_equal(b.state, a.state.astype(f32).astype(np.float64))
    np.testing.assert_array_equal(b.command, a.command.astype(f32).astype(np.float64))
    np.testing.assert_allclose(b.t, a.t, rtol=0, atol=float(np.finfo(f32).eps) * a.t[-1])
    np.testing.assert_array_equal(a.state, src.state)
    assert a.task_text == b.task_text == src.task
    assert a.duration == pytest.approx(b.duration, abs=1e-5)
    assert a.duration == pytest.approx(c.duration, abs=1e-9)
