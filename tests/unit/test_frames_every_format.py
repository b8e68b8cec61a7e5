"""The camera frame beside the evidence comes from every format with cameras: the JPEGs
of an xr_teleoperate folder, the MP4 video of a LeRobot episode (``sources.video``)
and the images of an MCAP file, named as a report names its episode (path, id,
format). Each fixture image shows its frame number (``fixtures_writers.code_image``),
so the test reads back *which* frame came."""

from __future__ import annotations

from pathlib import Path

from fixtures_writers import (
    G1_INSPIRE,
    frame_number,
    read_code,
    synthetic_episode,
    write_lerobot,
    write_mcap,
    write_xr_episode,
)

from dqaf_tui.sources.frame_at import frame_at

NAMES = list(G1_INSPIRE.joint_names)


def test_lerobot_episode_frame_from_its_video(tmp_path: Path) -> None:
    root = write_lerobot(tmp_path / "ds", [synthetic_episode(n=30, seed=1),
                                           synthetic_episode(n=30, seed=2)],
                         video_episodes=[1])
    frame = frame_at(root, 0.5, episode_id="episode_000001", fmt="lerobot")
    assert frame.image is not None, frame.caption
    assert read_code(frame.image) == frame_number(1, 15)
    assert frame.caption.endswith("at 0.5 s")
    none = frame_at(root, 0.5, episode_id="episode_000000", fmt="lerobot")
    assert none.image is None and "no camera frames" in none.caption


def test_mcap_frame_from_its_image_topic(tmp_path: Path) -> None:
    path = write_mcap(tmp_path / "take.mcap", synthetic_episode(n=20), NAMES,
                      image_topic="/camera/head/compressed")
    frame = frame_at(path, 0.3, fmt="mcap")
    assert frame.image is not None, frame.caption
    assert read_code(frame.image) == 9
    assert frame.caption == "/camera/head/compressed at 0.3 s"


def test_no_cameras_and_no_episode_are_captions(tmp_path: Path) -> None:
    """(The JPEGs of an xr_teleoperate folder: ``tests/tui/test_tui_widgets.py``.)"""
    folder = tmp_path / "episode_0001"
    write_xr_episode(folder, synthetic_episode(n=10, fps=10.0))
    frame = frame_at(folder, 0.5)
    assert frame.image is None and frame.caption.startswith("no camera frames for this episode")
    gone = frame_at(tmp_path / "nowhere", 1.0, fmt="mcap")
    assert gone.image is None and gone.caption.startswith("no camera frame")
