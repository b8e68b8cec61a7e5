"""watch and export started together on one tree assess each episode once (claims)."""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


def test_watch_and_export_together_assess_each_episode_once(tmp_path: Path) -> None:
    root = tmp_path / "D"
    root.mkdir()
    names = [f"episode_000{i}" for i in range(1, 9)]
    for name in names:
        shutil.copytree(SAMPLE / name, root / name)
    shutil.copy2(SAMPLE / "task.toml", root / "task.toml")
    py = [sys.executable, "-m", "dqaf_tui"]
    watch = subprocess.Popen([*py, "watch", str(root), "--headless", "--no-vlm",
                              "--exit-when-idle", "2", "--quiet-seconds", "1"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    export = subprocess.run([*py, "export", str(root), "--no-vlm"], capture_output=True,
                            text=True, timeout=300)
    watch.communicate(timeout=300)
    assert watch.returncode == 0
    with sqlite3.connect(root / ".dqaf" / "state.db") as conn:
        per = dict(conn.execute("SELECT e.key, count(a.id) FROM episodes e LEFT JOIN "
                                "assessments a ON a.episode_id = e.id GROUP BY e.key"))
    assert per == {name: 1 for name in names}, (per, export.stderr)
