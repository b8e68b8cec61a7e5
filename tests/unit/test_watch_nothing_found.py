"""``watch`` on a folder where the start-up scan finds no recorder episode folder: one
notice says so (no recordings yet; or the folder holds a LeRobot dataset or MCAP
files, which ``watch`` does not follow, and the command that assesses them), the
status names the backends at once instead of staying at ``starting``, and a take
recorded afterwards is assessed as usual. A real engine, store and file watcher."""

from __future__ import annotations

import shutil
from pathlib import Path

from waiting import Events, wait_for

from dqaf_tui.events import Assessed, Notice
from dqaf_tui.session import Session
from dqaf_tui.simulate import EpisodeSpec, write_episode
from dqaf_tui.watch.discovery import nothing_to_watch
from dqaf_tui.watch.engine import Engine


def _watch(root: Path, tmp_path: Path) -> tuple[Engine, Events]:
    events = Events()
    engine = Engine(root, Session(), state_dir=tmp_path / "state", on_event=events,
                    quiet_seconds=0.5)
    engine.start()
    return engine, events


def _dataset(at: Path) -> Path:
    (at / "meta").mkdir(parents=True)
    (at / "meta" / "info.json").write_text('{"codebase_version": "v2.1"}')
    return at


def test_an_empty_folder_says_so_once_and_then_follows_a_new_take(tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    root.mkdir()
    engine, events = _watch(root, tmp_path)
    try:
        notices = events.of(Notice)
        assert [(n.episode, n.severity) for n in notices] == [(None, "information")]
        assert notices[0].message.startswith(f"no recordings in {root} yet")
        assert engine.backends_status == "telemetry only (models off)"  # not "starting"
        write_episode(EpisodeSpec(seed=3, duration=6.0), root / "episode_0001")
        assert wait_for(lambda: bool(events.of(Assessed)), timeout=30)
        assert len(events.of(Notice)) == 1  # the scans after start-up say nothing more
    finally:
        engine.stop()


def test_a_lerobot_dataset_is_named_with_the_command_that_assesses_it(
        tmp_path: Path) -> None:
    root = _dataset(tmp_path / "g1 dataset")
    engine, events = _watch(root, tmp_path)
    try:
        (notice,) = events.of(Notice)
        assert notice.severity == "warning"
        assert notice.message == (
            f"{root} is a LeRobot dataset, not a recorder's folder: watch follows takes as "
            "they are recorded (episode folders with data.json); assess it with "
            f"`dqaf-tui analyze {root}`")
    finally:
        engine.stop()


def test_datasets_and_mcap_files_below_are_counted_hidden_ones_are_not(
        tmp_path: Path) -> None:
    root = tmp_path / "rec"
    _dataset(root / "b" / "second")
    _dataset(root / "a")
    (root / "bags").mkdir()
    for name in ("run1.mcap", "run2.mcap", "notes.txt"):
        (root / "bags" / name).write_bytes(b"")
    _dataset(root / ".cache" / "hidden")
    (root / ".cache" / "x.mcap").write_bytes(b"")
    notice = nothing_to_watch(root)
    message = notice.message
    assert notice.severity == "warning"
    assert message.startswith(f"{root} holds no recorder episode folders but 2 LeRobot "
                              "datasets (a, b/second) and 2 MCAP files: ")
    assert message.endswith(f"assess them with `dqaf-tui analyze {root}`")


def test_a_folder_with_recordings_gives_no_notice(tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    write_episode(EpisodeSpec(seed=4, duration=6.0), root / "episode_0001")
    _dataset(root / "exported")  # beside the recorder's folders: nothing to say
    engine, events = _watch(root, tmp_path)
    try:
        assert wait_for(lambda: bool(events.of(Assessed)), timeout=30)
        assert events.of(Notice) == []
    finally:
        engine.stop()
    shutil.rmtree(root)
