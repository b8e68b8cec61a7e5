"""MCAP reader: CDR and JSON channels, topic mapping, resampling, images, truncation."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from fixtures_writers import (
    G1_INSPIRE,
    SO101_NAMES,
    FixtureEpisode,
    read_code,
    synthetic_episode,
    write_mcap,
)

from dqaf_tui.episode import EpisodeState, SourceFormat
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.mcap_source import read_mcap_episode
from dqaf_tui.task import McapTopics

NAMES = list(G1_INSPIRE.joint_names)


def snake(name: str) -> str:
    """``kLeftShoulderPitch`` -> ``left_shoulder_pitch_joint`` (URDF style)."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name[1:]).lower() + "_joint"


def recovered(ep_warnings: list[str]) -> int | None:
    for w in ep_warnings:
        m = re.match(r"truncated, (\d+) messages recovered", w)
        if m:
            return int(m.group(1))
    return None


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_state_and_command_read_exactly(tmp_path: Path, encoding: str) -> None:
    src = synthetic_episode(n=45, seed=3)
    path = write_mcap(tmp_path / "ep_0003.mcap", src, NAMES, encoding=encoding)  # type: ignore[arg-type]
    ep = read_mcap_episode(path)
    assert ep.id == "ep_0003" and ep.source_format is SourceFormat.MCAP
    assert ep.status is EpisodeState.COMPLETE and ep.warnings == []
    assert ep.robot.name == "g1_inspire" and ep.fps == 30.0
    np.testing.assert_allclose(ep.t, src.t, atol=1e-9)
    np.testing.assert_array_equal(ep.state, src.state)
    np.testing.assert_array_equal(ep.command, src.command)
    assert ep.meta["state_topic"] == "/robot/joint_states"
    assert ep.meta["command_topic"] == "/robot/joint_command"


def test_urdf_style_names_in_any_order_map_onto_the_g1_profile(tmp_path: Path) -> None:
    src = synthetic_episode(n=20, seed=1)
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(NAMES))
    shuffled = FixtureEpisode(src.state[:, perm], src.command[:, perm])
    names = [snake(NAMES[i]) for i in perm]
    ep = read_mcap_episode(write_mcap(tmp_path / "a.mcap", shuffled, names))
    assert ep.robot.name == "g1_inspire"
    np.testing.assert_array_equal(ep.state, src.state)
    np.testing.assert_array_equal(ep.command, src.command)


def test_joints_outside_the_profile_are_ignored_with_a_warning(tmp_path: Path) -> None:
    src = synthetic_episode(n=10, dim=len(NAMES) + 2, seed=2)
    names = ["waist_yaw_joint", *NAMES, "left_hip_pitch_joint"]
    ep = read_mcap_episode(write_mcap(tmp_path / "a.mcap", src, names))
    assert ep.robot.name == "g1_inspire"
    np.testing.assert_array_equal(ep.state, src.state[:, 1:-1])
    assert any("2 joints outside profile g1_inspire ignored" in w for w in ep.warnings)


def test_unknown_joint_names_give_a_generic_profile(tmp_path: Path) -> None:
    src = synthetic_episode(n=10, dim=6, seed=4)
    ep = read_mcap_episode(write_mcap(tmp_path / "so101.mcap", src, SO101_NAMES,
                                      encoding="json"))
    assert list(ep.robot.joint_names) == SO101_NAMES
    np.testing.assert_array_equal(ep.command, src.command)
    assert any("saturation needs calibration" in w for w in ep.warnings)


def test_commands_are_held_onto_the_state_time_base(tmp_path: Path) -> None:
    src = synthetic_episode(n=30, seed=5)  # state at 30 Hz
    cmd_t = 0.05 + np.arange(30) / 10.0  # commands at 10 Hz, first one after 1.5 samples
    path = write_mcap(tmp_path / "zoh.mcap", src, NAMES, command_times=cmd_t)
    ep = read_mcap_episode(path)
    for i, t in enumerate(src.t):
        j = np.searchsorted(cmd_t, t, side="right") - 1
        if j < 0:
            assert np.isnan(ep.command[i]).all()
        else:
            np.testing.assert_array_equal(ep.command[i], src.command[j])
    assert "2 state samples before the first command: command NaN there" in ep.warnings


def test_ambiguous_state_topics_list_the_topics(tmp_path: Path) -> None:
    src = synthetic_episode(n=10)
    path = write_mcap(tmp_path / "a.mcap", src, NAMES, extra_joint_topics=["/left/joint_states"])
    with pytest.raises(EpisodeReadError) as err:
        read_mcap_episode(path)
    msg = str(err.value)
    assert "ambiguous state topic" in msg and "state_topic" in msg
    assert "/left/joint_states (sensor_msgs/msg/JointState)" in msg
    assert "/robot/joint_states (sensor_msgs/msg/JointState)" in msg
    ep = read_mcap_episode(path, topics=McapTopics(state_topic="/robot/joint_states"))
    np.testing.assert_array_equal(ep.state, src.state)


def test_ambiguous_command_topics_and_configured_topics(tmp_path: Path) -> None:
    src = synthetic_episode(n=10)
    path = write_mcap(tmp_path / "a.mcap", src, NAMES, state_topic="/joint_states",
                      command_topic="/arm/cmd", extra_joint_topics=["/hand/target"])
    with pytest.raises(EpisodeReadError, match="ambiguous command topic"):
        read_mcap_episode(path)
    ep = read_mcap_episode(path, topics=McapTopics(command_topic="/arm/cmd"))
    np.testing.assert_array_equal(ep.command, src.command)
    ep = read_mcap_episode(path, topics=McapTopics(command_topic="/hand/target"))
    np.testing.assert_array_equal(ep.command, src.state)  # that topic carries the states
    with pytest.raises(EpisodeReadError, match="'/nope' not in the file"):
        read_mcap_episode(path, topics=McapTopics(state_topic="/nope"))


def test_no_command_topic_gives_nan_commands_and_a_warning(tmp_path: Path) -> None:
    src = synthetic_episode(n=10)
    ep = read_mcap_episode(write_mcap(tmp_path / "a.mcap", src, NAMES, command_topic=None))
    assert np.isnan(ep.command).all()
    np.testing.assert_array_equal(ep.state, src.state)
    assert any(w.startswith("no command topic found") for w in ep.warnings)


def test_no_state_topic_is_a_read_error_listing_topics(tmp_path: Path) -> None:
    src = synthetic_episode(n=5)
    path = write_mcap(tmp_path / "a.mcap", src, NAMES, state_topic="/arm/command",
                      command_topic=None)
    with pytest.raises(EpisodeReadError, match=r"no JointState state topic.*/arm/command"):
        read_mcap_episode(path)


@pytest.mark.parametrize(("encoding", "chunked"), [("cdr", True), ("json", True),
                                                   ("json", False)])
def test_truncated_files_recover_every_complete_record(tmp_path: Path, encoding: str,
                                                       chunked: bool) -> None:
    src = synthetic_episode(n=120, seed=7)
    full = write_mcap(tmp_path / "full.mcap", src, NAMES, encoding=encoding,  # type: ignore[arg-type]
                      chunk_size=3000, use_chunking=chunked).read_bytes()
    counts = []
    for frac in (0.25, 0.5, 0.75, 0.97):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(full[:int(len(full) * frac)])
        ep = read_mcap_episode(cut)
        assert ep.status is EpisodeState.ABORTED
        n = recovered(ep.warnings)
        assert n is not None and 0 < n <= 2 * src.n, ep.warnings
        counts.append(n)
        k = ep.n_frames
        assert 0 < k <= src.n
        np.testing.assert_array_equal(ep.state, src.state[:k])
        np.testing.assert_allclose(ep.t, src.t[:k], atol=1e-9)
    assert counts == sorted(counts) and counts[0] < counts[1] < counts[2]
    cut = tmp_path / "minus1.mcap"
    cut.write_bytes(full[:-1])  # only the closing magic is damaged: all messages kept
    ep = read_mcap_episode(cut)
    assert ep.status is EpisodeState.ABORTED and recovered(ep.warnings) == 2 * src.n
    np.testing.assert_array_equal(ep.command, src.command)


def test_unfinished_file_is_aborted_with_its_complete_chunks(tmp_path: Path) -> None:
    src = synthetic_episode(n=200, seed=8)
    path = write_mcap(tmp_path / "a.mcap", src, NAMES, chunk_size=4000, finish=False)
    ep = read_mcap_episode(path)
    assert ep.status is EpisodeState.ABORTED
    n = recovered(ep.warnings)  # the chunk being built when the writer stopped is lost
    assert n is not None and 2 * src.n - 10 < n < 2 * src.n
    assert src.n - 10 < ep.n_frames <= src.n
    np.testing.assert_array_equal(ep.state, src.state[:ep.n_frames])


@pytest.mark.parametrize("content", [b"", b"\x89MC", b"not an mcap file at all" * 10])
def test_not_mcap_is_a_read_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(EpisodeReadError, match=r"bad\.mcap: is not MCAP"):
        read_mcap_episode(path)


def test_valid_magic_then_zeros_is_refused_at_the_first_record(tmp_path: Path) -> None:
    """The magic bytes, then 5 MB of zeros: no Header record follows the magic, so the
    file is refused there instead of being walked to its end as empty records."""
    path = tmp_path / "zeros.mcap"
    path.write_bytes(b"\x89MCAP0\r\n" + bytes(5_000_000))
    with pytest.raises(EpisodeReadError, match=r"is not MCAP \(no header record"):
        read_mcap_episode(path)


@pytest.mark.parametrize(("encoding", "chunked"), [("cdr", True), ("json", True),
                                                   ("json", False)])
def test_compressed_images_decode_on_read(tmp_path: Path, encoding: str, chunked: bool) -> None:
    src = synthetic_episode(n=25, seed=9)
    topic = "/head/image/compressed" if encoding == "cdr" else "/head/foxglove"
    path = write_mcap(tmp_path / "img.mcap", src, NAMES, encoding=encoding,  # type: ignore[arg-type]
                      image_topic=topic, chunk_size=5000, use_chunking=chunked)
    ep = read_mcap_episode(path)
    cam = ep.frames[topic]
    assert cam.camera == topic and len(cam.times()) == src.n
    np.testing.assert_allclose(cam.times(), src.t, atol=1e-6)
    order = [24, 0, 7, 8, 3, 24, 12]
    assert [read_code(cam.read(i)) for i in order] == order
    assert cam.read(25) is None
    small = cam.read(1, max_side=16)
    assert small is not None and max(small.shape[:2]) == 16


def test_image_topics_from_the_task_file_select_cameras(tmp_path: Path) -> None:
    src = synthetic_episode(n=5)
    path = write_mcap(tmp_path / "img.mcap", src, NAMES, image_topic="/cam_a")
    assert list(read_mcap_episode(path).frames) == ["/cam_a"]
    assert read_mcap_episode(path, topics=McapTopics(image_topics=["/cam_b"])).frames == {}
