"""``dqaf-tui watch``'s command line: what it refuses before the engine or the UI starts.

A ``--task`` file that is missing, or that does not load (invalid TOML, an unknown
key), is a usage error (exit status 2) with the task file's message, in the TUI and in
``--headless`` alike: nothing is watched, no episode fails with it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from dqaf_tui.cli import main

BAD_TASKS = {
    "invalid TOML": ('name = "pick"\nplan = [\n', "is not valid TOML"),
    "unknown key": ('name = "pick"\nrobto = "g1_inspire"\n', "unknown key 'robto'"),
    "bad value": ('name = "pick"\n[analysis]\nsegment_seconds = -1\n', "segment_seconds"),
}


@pytest.fixture
def recordings(tmp_path: Path) -> Path:
    root = tmp_path / "recordings"
    (root / "episode_0001").mkdir(parents=True)
    (root / "episode_0001" / "data.json").write_text("{}")
    return root


@pytest.fixture
def no_tui(monkeypatch: pytest.MonkeyPatch) -> list[tuple]:
    """Replaces the TUI: records that it would have started."""
    started: list[tuple] = []
    monkeypatch.setattr("dqaf_tui.app.run_app", lambda *a, **kw: started.append(a) or 0)
    return started


def _task(tmp_path: Path, text: str) -> Path:
    task = tmp_path / "task.toml"
    task.write_text(text)
    return task


@pytest.mark.parametrize("case", sorted(BAD_TASKS))
def test_a_malformed_task_file_is_refused_before_the_ui_starts(
        tmp_path: Path, recordings: Path, no_tui: list, capsys, case: str) -> None:
    text, words = BAD_TASKS[case]
    task = _task(tmp_path, text)
    code = main(["watch", str(recordings), "--task", str(task), "--no-vlm",
                 "--operator", "ana", "--state-dir", str(tmp_path / "state")])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert no_tui == [], "the UI started with a malformed task file"
    assert f"--task {task}:" in err and words in err, err
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("case", sorted(BAD_TASKS))
def test_headless_refuses_a_malformed_task_file_too(
        tmp_path: Path, recordings: Path, capsys, case: str) -> None:
    text, words = BAD_TASKS[case]
    task = _task(tmp_path, text)
    code = main(["watch", str(recordings), "--task", str(task), "--no-vlm", "--headless",
                 "--exit-when-idle", "0.2", "--state-dir", str(tmp_path / "state")])
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert out == "", "the engine ran and printed events"
    assert words in err and "Traceback" not in err


def test_a_missing_task_file_is_refused_the_same_way(
        tmp_path: Path, recordings: Path, no_tui: list, capsys) -> None:
    code = main(["watch", str(recordings), "--task", str(tmp_path / "nope.toml"),
                 "--no-vlm", "--operator", "ana", "--state-dir", str(tmp_path / "state")])
    _, err = capsys.readouterr()
    assert code == 2 and no_tui == []
    assert "nope.toml: no such task file" in err


def test_a_valid_task_file_starts_the_ui(tmp_path: Path, recordings: Path, no_tui: list,
                                         capsys) -> None:
    task = _task(tmp_path, 'name = "pick"\nplan = ["reach", "grasp"]\n')
    code = main(["watch", str(recordings), "--task", str(task), "--no-vlm",
                 "--operator", "ana", "--state-dir", str(tmp_path / "state")])
    assert code == 0, capsys.readouterr().err
    assert len(no_tui) == 1
