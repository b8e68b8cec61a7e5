"""Collecting assessments: missing and outdated episodes are assessed, current ones reused,
keys named as the watcher names them."""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest
from analytics_fixtures import simulated_task

from dqaf_tui.analytics.collect import collect
from dqaf_tui.cli import main
from dqaf_tui.session import Session
from dqaf_tui.store import Store, episode_key
from dqaf_tui.watch.discovery import scan


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulated_task(tmp_path_factory.mktemp("sim") / "pick", seed=5)


@pytest.fixture
def task_dir(pristine: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(pristine, tmp_path / "pick"))


def test_assesses_missing_then_reuses(task_dir: Path, tmp_path: Path) -> None:
    root = task_dir.resolve()
    watcher_keys = [episode_key(root, d) for d in scan(root)]
    with Store.open(tmp_path / "state") as store:
        first = collect(task_dir, Session(), store)
        assert sorted(first.assessed) == sorted(watcher_keys)
        assert sorted(first.keys) == sorted(watcher_keys) and len(watcher_keys) == 11
        assert first.failures == []
        row = store.episode("episode_0001")
        assert row.state == "assessed" and row.task == "pick_can"
        assert store.latest_assessment("episode_0001").report["thresholds"]["source"] == \
            "calibrated"
        again = collect(task_dir, Session(), store)
        assert again.assessed == [] and sorted(again.keys) == sorted(watcher_keys)


def test_changed_episode_and_new_thresholds_are_outdated(task_dir: Path, tmp_path: Path) -> None:
    with Store.open(tmp_path / "state") as store:
        collect(task_dir, Session(), store)
        data = task_dir / "episode_0002" / "data.json"
        later = time.time() + 5
        os.utime(data, (later, later))       # content fingerprint changes
        assert collect(task_dir, Session(), store).assessed == ["episode_0002"]
        assert len(store.assessment_history("episode_0002")) == 2
        assert len(store.assessment_history("episode_0003")) == 1
        # recalibrated at another percentile: the stored thresholds are outdated
        assert main(["calibrate", str(task_dir / "experts"), "--task",
                     str(task_dir / "task.toml"), "--percentile", "80"]) == 0
        assert len(collect(task_dir, Session(), store).assessed) == 11
        assert len(collect(task_dir, Session(), store, reassess=True).assessed) == 11
        assert collect(task_dir, Session(), store).assessed == []


def test_sub_folder_reuses_the_keys_of_the_tree(task_dir: Path, tmp_path: Path) -> None:
    with Store.open(tmp_path / "state") as store:
        collect(task_dir, Session(), store)
        sub = collect(task_dir / "experts", Session(), store)
        assert sub.assessed == []
        assert sorted(sub.keys) == [f"experts/episode_000{i}" for i in range(1, 6)]
        assert len(store.episodes()) == 11   # no second copy under other keys


def test_unreadable_and_in_progress_episodes(task_dir: Path, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = task_dir / "episode_0099"
    bad.mkdir()
    (bad / "data.json").write_text("{ not json")
    with Store.open(tmp_path / "state") as store:
        got = collect(task_dir, Session(), store)
        assert [k for k, _ in got.failures] == ["episode_0099"]
        assert "episode_0099" not in got.keys and len(got.keys) == 11
        assert store.episode("episode_0099").state == "failed"
        store.set_state("episode_0001", "recording")   # a watcher is on it, files fresh
        os.utime(task_dir / "episode_0001" / "data.json")
        got = collect(task_dir, Session(), store)
        assert got.in_progress == ["episode_0001"] and "episode_0001" not in got.keys
    code = main(["report", str(task_dir), "--state-dir", str(tmp_path / "state2"), "--json"])
    assert code == 1                                     # one episode could not be read
    assert "episode_0099" in capsys.readouterr().err
