"""A folder deleted while it is recorded is said to be deleted, not 'the recorder
stopped before writing it'."""

from __future__ import annotations

import shutil
from pathlib import Path

from recorder_fixtures import record

from dqaf_tui.episode import EpisodeState
from dqaf_tui.watch.tracker import Tracker


def test_a_folder_deleted_while_recording_fails_saying_so(tmp_path: Path) -> None:
    folder = tmp_path / "episode_0001"
    record(folder, n=5, finish=False)
    tracker = Tracker("episode_0001", folder, quiet_seconds=0.2)
    assert tracker.tick() == EpisodeState.RECORDING
    shutil.rmtree(folder)
    assert tracker.tick() == EpisodeState.FAILED
    assert tracker.reason is not None and "deleted or moved" in tracker.reason
    assert "before writing it" not in tracker.reason
