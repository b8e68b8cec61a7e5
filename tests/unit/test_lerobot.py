"""LeRobot reader: v2.1 and v3.0 layouts, joint-name shapes, profiles, videos, real data."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fixtures_writers import (
    G1_INSPIRE,
    SO101_NAMES,
    VIDEO_KEY,
    FixtureEpisode,
    cut_media_data,
    frame_number,
    read_code,
    synthetic_episode,
    write_lerobot,
    write_video,
)

from dqaf_tui.episode import EpisodeState, SourceFormat
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.robots import get_profile
from dqaf_tui.sources.lerobot import LeRobotDataset, read_lerobot_dataset, read_lerobot_episode

F32 = np.float32


def f32(a: np.ndarray) -> np.ndarray:
    """What a float32 parquet column gives back."""
    return np.asarray(a).astype(F32).astype(np.float64)


def episodes(k: int = 3, dim: int = G1_INSPIRE.dim, task: str | None = None,
             ) -> list[FixtureEpisode]:
    out = [synthetic_episode(n=30 + 7 * i, dim=dim, seed=i) for i in range(k)]
    if task is not None:
        for e in out:
            e.task = task
    return out


def test_v21_reads_every_episode_with_restarting_time(tmp_path: Path) -> None:
    eps = episodes(3)
    eps[2].task = "Put the can back."
    root = write_lerobot(tmp_path / "ds", eps)
    got = list(read_lerobot_dataset(root))
    assert [e.id for e in got] == ["episode_000000", "episode_000001", "episode_000002"]
    for ep, src in zip(got, eps, strict=True):
        assert ep.source_format is SourceFormat.LEROBOT and ep.status is EpisodeState.COMPLETE
        assert ep.robot.name == "g1_inspire" and ep.fps == 30.0
        assert ep.t[0] == 0.0 and ep.n_frames == src.n
        np.testing.assert_allclose(ep.t, f32(src.t), atol=1e-7)
        np.testing.assert_array_equal(ep.state, f32(src.state))
        np.testing.assert_array_equal(ep.command, f32(src.command))
        assert ep.warnings == []
    assert [e.task_text for e in got] == [eps[0].task, eps[1].task, "Put the can back."]


def test_v21_task_text_from_tasks_jsonl_when_episodes_list_none(tmp_path: Path) -> None:
    eps = episodes(2)
    eps[1].task = "Wave."
    root = write_lerobot(tmp_path / "ds", eps)
    (root / "meta" / "episodes.jsonl").write_text(
        "".join(json.dumps({"episode_index": i, "length": e.n}) + "\n"
                for i, e in enumerate(eps)))
    assert [e.task_text for e in read_lerobot_dataset(root)] == [eps[0].task, "Wave."]
    (root / "meta" / "episodes.jsonl").unlink()  # no episode list: the files present
    assert [e.n_frames for e in read_lerobot_dataset(root)] == [eps[0].n, eps[1].n]


@pytest.mark.parametrize("shape", ["list", "nested", "motors"])
def test_every_names_shape_maps_columns_by_name(tmp_path: Path, shape: str) -> None:
    eps = episodes(1)
    order = list(reversed(range(G1_INSPIRE.dim)))  # stored columns in reverse order
    root = write_lerobot(tmp_path / "ds", eps, names_shape=shape, column_order=order,  # type: ignore[arg-type]
                         robot_type="some_g1")
    ep = read_lerobot_episode(root, 0)
    assert ep.robot.name == "g1_inspire"
    np.testing.assert_array_equal(ep.state, f32(eps[0].state))
    np.testing.assert_array_equal(ep.command, f32(eps[0].command))
    assert not any("assumed" in w or "generic" in w for w in ep.warnings)


@pytest.mark.parametrize(("profile", "robot_type"), [
    ("g1_dex3", "Unitree_G1_Dex3"), ("g1_dex1", "Unitree_G1_Gripper"),
    ("g1_inspire", "Unitree_G1_Inspire"), ("g1_brainco", "Unitree_G1_Brainco")])
def test_g1_conversions_by_name_and_by_length(tmp_path: Path, profile: str,
                                              robot_type: str) -> None:
    prof = get_profile(profile)
    eps = episodes(1, dim=prof.dim)
    named = read_lerobot_episode(write_lerobot(tmp_path / "named", eps,
                                               names=list(prof.joint_names),
                                               robot_type="robot"), 0)
    unnamed = read_lerobot_episode(write_lerobot(tmp_path / "unnamed", eps, names_shape="none",
                                                 names=list(prof.joint_names),
                                                 robot_type=robot_type), 0)
    for ep in (named, unnamed):
        assert ep.robot.name == profile
        np.testing.assert_array_equal(ep.state, f32(eps[0].state))
    assert not any("assumed" in w for w in unnamed.warnings)


def test_unnamed_26_values_without_hand_in_robot_type_assume_inspire(tmp_path: Path) -> None:
    root = write_lerobot(tmp_path / "ds", episodes(1), names_shape="none", robot_type="G1")
    ep = read_lerobot_episode(root, 0)
    assert ep.robot.name == "g1_inspire"
    assert any("Inspire assumed" in w for w in ep.warnings)
    brainco = read_lerobot_episode(root, 0, robot_hint="g1_brainco")
    assert brainco.robot.name == "g1_brainco"


def test_robot_hint_that_fits_nothing_is_a_read_error(tmp_path: Path) -> None:
    root = write_lerobot(tmp_path / "ds", episodes(1), names_shape="none", robot_type="G1")
    with pytest.raises(EpisodeReadError, match="g1_dex3"):
        read_lerobot_episode(root, 0, robot_hint="g1_dex3")


def test_so101_arm_gets_a_generic_profile_with_a_calibration_warning(tmp_path: Path) -> None:
    eps = episodes(2, dim=6)
    order = [5, 0, 1, 2, 3, 4]  # gripper stored first: the profile puts it in the hand
    root = write_lerobot(tmp_path / "ds", eps, names=SO101_NAMES, names_shape="list",
                         robot_type="so101_follower", column_order=order)
    ep = read_lerobot_episode(root, 1)
    assert ep.robot.name == "so101_follower"
    assert list(ep.robot.joint_names) == SO101_NAMES
    lo, hi = ep.robot.limits()
    assert np.isnan(lo).all() and np.isnan(hi).all()
    np.testing.assert_array_equal(ep.state, f32(eps[1].state))
    np.testing.assert_array_equal(ep.part(ep.hands()[0]), f32(eps[1].command[:, 5:]))
    assert any("saturation needs calibration" in w for w in ep.warnings)


def test_variable_length_list_columns(tmp_path: Path) -> None:
    eps = episodes(2)
    root = write_lerobot(tmp_path / "ds", eps, variable_lists=True)
    ep = read_lerobot_episode(root, 1)
    np.testing.assert_array_equal(ep.command, f32(eps[1].command))


def test_v30_several_episodes_per_file_and_video_spans(tmp_path: Path) -> None:
    eps = episodes(5)
    root = write_lerobot(tmp_path / "ds", eps, version="v3.0", per_file=2,
                         video_episodes=range(5), tasks_in_episodes=False)
    assert len(list((root / "data" / "chunk-000").glob("*.parquet"))) == 3
    ds = LeRobotDataset(root)
    assert [h.id for h in ds] == [f"episode_{i:06d}" for i in range(5)]
    for h in ds:
        ep = h.load()
        src = eps[h.index]
        np.testing.assert_array_equal(ep.state, f32(src.state))
        np.testing.assert_allclose(ep.t, f32(src.t), atol=1e-7)
        assert ep.task_text == src.task  # from meta/tasks.parquet via task_index
        cam = ep.frames["cam_high"]
        assert len(cam.times()) == src.n
        np.testing.assert_allclose(cam.times(), src.t, atol=1e-3)
        for i in (0, src.n - 1, 3, 1):
            assert read_code(cam.read(i)) == frame_number(h.index, i)
        assert ep.warnings == []


def test_v21_video_frames_decode_on_demand_in_any_order(tmp_path: Path) -> None:
    eps = episodes(3)
    root = write_lerobot(tmp_path / "ds", eps, video_episodes=[1])
    ep = read_lerobot_episode(root, 1)
    cam = ep.frames["cam_high"]
    assert cam.camera == "cam_high" and len(cam.times()) == eps[1].n
    order = [20, 21, 22, 5, 36, 0, 11, 11, 30, 2]
    assert [read_code(cam.read(i)) for i in order] == [frame_number(1, i) for i in order]
    assert cam.read(eps[1].n) is None and cam.read(-1) is None
    small = cam.read(4, max_side=32)
    assert small is not None and max(small.shape[:2]) == 32 and small.dtype == np.uint8


def test_missing_video_is_a_warning_and_telemetry_stays(tmp_path: Path) -> None:
    eps = episodes(4)
    root = write_lerobot(tmp_path / "ds", eps, video_episodes=[0, 2])
    got = {e.id: e for e in read_lerobot_dataset(root)}
    assert set(got["episode_000000"].frames) == {"cam_high"}
    ep3 = got["episode_000003"]
    assert ep3.frames == {}
    assert f"video {VIDEO_KEY} missing for episode 3: telemetry only" in ep3.warnings
    np.testing.assert_array_equal(ep3.state, f32(eps[3].state))


@pytest.mark.parametrize("damage", ["garbage", "no_frames", "truncated"])
def test_undecodable_video_is_a_warning_not_an_empty_video(tmp_path: Path, damage: str) -> None:
    eps = episodes(2)
    root = write_lerobot(tmp_path / "ds", eps, video_episodes=[0, 1])
    video = root / f"videos/chunk-000/{VIDEO_KEY}/episode_000001.mp4"
    if damage == "garbage":
        video.write_bytes(b"\x00not a video\x01" * 100)
    elif damage == "no_frames":  # opens, claims 37 frames in its header, holds none
        cut_media_data(write_video(video, list(range(eps[1].n)), faststart=True))
    else:
        video.write_bytes(video.read_bytes()[:300])
    ep = read_lerobot_episode(root, 1)
    assert ep.frames == {}
    assert any(w.startswith(f"video {VIDEO_KEY} of episode 1 cannot be decoded")
               and w.endswith("telemetry only") for w in ep.warnings), ep.warnings
    assert read_lerobot_episode(root, 0).frames  # the intact one still has its video


def test_handles_are_lazy_and_a_missing_data_file_fails_alone(tmp_path: Path) -> None:
    eps = episodes(4)
    root = write_lerobot(tmp_path / "ds", eps)
    missing = root / "data/chunk-000/episode_000002.parquet"
    missing.unlink()
    handles = LeRobotDataset(root).handles()  # listing reads no data file
    assert [h.index for h in handles] == [0, 1, 2, 3]
    with pytest.raises(EpisodeReadError) as err:
        handles[2].load()
    assert err.value.path == missing
    assert handles[3].load().n_frames == eps[3].n


def test_malformed_metadata_is_a_read_error(tmp_path: Path) -> None:
    root = write_lerobot(tmp_path / "ds", episodes(1))
    (root / "meta" / "info.json").write_text("{not json")
    with pytest.raises(EpisodeReadError, match=r"info\.json"):
        LeRobotDataset(root)
    (root / "meta" / "info.json").write_text(json.dumps({"fps": 30}))
    with pytest.raises(EpisodeReadError, match="features"):
        LeRobotDataset(root)


# --- the real G1 Inspire dataset ---------------------------------------------------------

def _lengths(root: Path) -> dict[int, int]:
    lines = (root / "meta" / "episodes.jsonl").read_text().splitlines()
    return {r["episode_index"]: r["length"] for r in map(json.loads, lines)}


@pytest.mark.realdata
def test_real_dataset_reads_all_12_episodes(real_data_dir: Path) -> None:
    import pyarrow.parquet as pq

    lengths = _lengths(real_data_dir)
    got = list(read_lerobot_dataset(real_data_dir))
    assert len(got) == 12
    for ep in got:
        i = int(ep.meta["episode_index"])  # type: ignore[call-overload]
        assert ep.id == f"episode_{i:06d}" and ep.n_frames == lengths[i]
        assert ep.robot.name == "g1_inspire" and ep.fps == 30.0
        assert ep.task_text == "Pick up the yellow bottle on the table."
        assert ep.t[0] == 0.0 and (np.diff(ep.t) > 0).all()
        missing = f"video {VIDEO_KEY} missing for episode {i}: telemetry only"
        assert (missing in ep.warnings) == (i not in (1, 2, 4))
        assert set(ep.frames) == ({"cam_high"} if i in (1, 2, 4) else set())
    raw = pq.read_table(real_data_dir / "data/chunk-000/episode_000007.parquet")
    np.testing.assert_array_equal(got[7].command,
                                  np.stack(raw["action"].to_numpy(zero_copy_only=False)))


@pytest.mark.realdata
@pytest.mark.slow
def test_real_videos_decode_to_the_episode_length(real_data_dir: Path) -> None:
    lengths = _lengths(real_data_dir)
    ds = LeRobotDataset(real_data_dir)
    for i in (1, 2, 4):
        cam = ds.episode(i).load().frames["cam_high"]
        assert len(cam.times()) == lengths[i]
        decoded = [cam.read(k, max_side=None) for k in range(lengths[i])]
        assert all(f is not None and f.shape == (480, 640, 3) for f in decoded)
        assert cam.read(lengths[i]) is None
