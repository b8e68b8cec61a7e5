"""Hostile trees and concurrent processes against the real commands (``python -m
dqaf_tui ...`` as processes, real files, real SQLite): a second watcher, a folder name
that is not UTF-8, a renamed task folder, symbolic links out of the tree, a huge
data.json."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.slow

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"
BAD_NAME = os.fsdecode(b"ep\xff")


def dqaf(*argv: str | Path, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "dqaf_tui", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout,
                          errors="backslashreplace")


def events(stdout: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in stdout.splitlines() if line.strip()]


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """Three sample episodes and the sample task file, no state folder."""
    root = tmp_path / "D"
    root.mkdir()
    for name in ("episode_0001", "episode_0002", "episode_0003"):
        shutil.copytree(SAMPLE / name, root / name, copy_function=shutil.copy2)
    shutil.copy2(SAMPLE / "task.toml", root / "task.toml")
    return root


# ---- one watcher per state folder -------------------------------------------------
def test_a_second_watcher_on_one_state_folder_is_refused(tree: Path, tmp_path: Path) -> None:
    state = tmp_path / "state"
    first = subprocess.Popen(
        [sys.executable, "-m", "dqaf_tui", "watch", str(tree), "--headless", "--no-vlm",
         "--state-dir", str(state)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert first.stdout is not None
        first.stdout.readline()  # its first event: it is watching
        second = dqaf("watch", tree, "--headless", "--no-vlm", "--state-dir", state,
                      "--exit-when-idle", "1", timeout=60)
        assert second.returncode == 1 and second.stdout == ""
        assert f"another dqaf-tui watch (pid {first.pid})" in second.stderr
        assert "Traceback" not in second.stderr
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert first.returncode == 0
    again = dqaf("watch", tree, "--headless", "--no-vlm", "--state-dir", state,
                 "--exit-when-idle", "1", timeout=120)
    assert again.returncode == 0, again.stderr
