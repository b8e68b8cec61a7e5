"""A task file whose ``[reference]`` episodes cannot be read (the README's old example:
a task file copied to another folder loses its relative reference paths) is warned
about by ``calibrate`` and under the ``analyze`` table, not only in the JSON."""

from __future__ import annotations

from pathlib import Path

import pytest

from dqaf_tui.cli import main
from dqaf_tui.simulate import simulate


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("refs") / "pick"
    simulate(out, n_good=1, n_bad=0, n_experts=5, images=False, seed=5)
    return out


def task_text(reference: str) -> str:
    return ('name = "pick"\nrobot = "g1_inspire"\nplan = ["Reach", "Grasp", "Lift", '
            f'"Put down", "Release"]\n\n[reference]\nepisode = "{reference}"\n'
            'episodes = ["experts/episode_0002", "experts/episode_0003"]\n')


def words(text: str) -> str:
    return " ".join(text.split())


def test_copied_task_file_warns_in_calibrate_and_under_the_table(
        tree: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    moved = tmp_path / "elsewhere" / "task.toml"
    moved.parent.mkdir()
    moved.write_text(task_text("experts/episode_0001"), encoding="utf-8")
    assert main(["calibrate", str(tree / "experts"), "--task", str(moved)]) == 0
    err = words(capsys.readouterr().err)
    missing = moved.parent / "experts" / "episode_0001"
    assert f"warning: reference {missing} (no such file or folder) cannot be read" in err
    assert "relative to the task file" in err

    episode = sorted(p for p in tree.iterdir() if p.name.startswith("episode_"))[0]
    assert main(["analyze", str(episode), "--task", str(moved), "--no-vlm"]) == 0
    out = words(capsys.readouterr().out)
    assert f"1 episode(s) have no progress trace: the references of {moved} cannot " \
           "be read" in out
    assert str(missing) in out and "[reference] are relative to the task file" in out


def test_readable_references_give_no_warning(tree: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    task = tree / "task.toml"
    task.write_text(task_text("experts/episode_0001"), encoding="utf-8")
    episode = sorted(p for p in tree.iterdir() if p.name.startswith("episode_"))[0]
    assert main(["analyze", str(episode), "--task", str(task), "--no-vlm"]) == 0
    out = capsys.readouterr().out
    assert "no progress trace" not in out and "warning" not in out
