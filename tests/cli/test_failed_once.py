"""A failed episode whose file grows and fails again for the same reason is announced
once (watch --headless as a process)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


def test_a_failed_episode_that_grows_is_announced_once(tmp_path: Path) -> None:
    root = tmp_path / "D"
    (root / "episode_0001").mkdir(parents=True)
    shutil.copy2(SAMPLE / "task.toml", root / "task.toml")
    (root / "episode_0001" / "data.json").write_text("garbage")
    watch = subprocess.Popen(
        [sys.executable, "-m", "dqaf_tui", "watch", str(root), "--headless", "--no-vlm",
         "--state-dir", str(tmp_path / "state"), "--exit-when-idle", "4",
         "--quiet-seconds", "0.5"], stdout=subprocess.PIPE, text=True)
    assert watch.stdout is not None
    seen = []
    for line in watch.stdout:
        seen.append(json.loads(line))
        if seen[-1]["event"] == "error":
            break
    time.sleep(0.5)
    with open(root / "episode_0001" / "data.json", "a") as f:
        f.write(" and more garbage")
    rest, _ = watch.communicate(timeout=120)
    seen += [json.loads(line) for line in rest.splitlines()]
    failed = [e for e in seen if e["event"] == "state" and e["state"] == "failed"]
    errors = [e for e in seen if e["event"] == "error"]
    assert len(failed) == 2  # tracked again when it grew, and failed again
    assert len(errors) == 1, errors  # but said once
