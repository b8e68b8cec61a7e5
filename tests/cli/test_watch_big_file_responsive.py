"""A large data.json found at start is read a piece per tick: a take recorded meanwhile
is followed without waiting for it."""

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


def test_a_large_file_does_not_hold_up_the_watch_loop(tmp_path: Path) -> None:
    root = tmp_path / "D"
    root.mkdir()
    shutil.copy2(SAMPLE / "task.toml", root / "task.toml")
    doc = json.loads((SAMPLE / "episode_0001" / "data.json").read_text())
    big = root / "episode_big"
    big.mkdir()
    with open(big / "data.json", "w") as f:
        f.write('{\n    "info": ' + json.dumps(doc["info"]) + ',\n    "text": '
                + json.dumps(doc["text"]) + ',\n    "data": [\n')
        frames = doc["data"] * 160  # about 225 MB: seconds to parse whole
        f.write(",\n".join(json.dumps({**fr, "idx": i}, indent=4)
                           for i, fr in enumerate(frames)))
        f.write("\n]\n}")
    watch = subprocess.Popen(
        [sys.executable, "-m", "dqaf_tui", "watch", str(root), "--headless", "--no-vlm",
         "--state-dir", str(tmp_path / "state"), "--exit-when-idle", "2",
         "--quiet-seconds", "1", "--no-live"], stdout=subprocess.PIPE, text=True)
    assert watch.stdout is not None
    for line in watch.stdout:
        if json.loads(line)["event"] == "discovered":
            break
    t0 = time.monotonic()
    shutil.copytree(SAMPLE / "episode_0002", root / "episode_new")
    seen_at = None
    rest = []
    for line in watch.stdout:
        ev = json.loads(line)
        rest.append(ev)
        if ev["episode"] == "episode_new" and ev["event"] == "state" and seen_at is None:
            seen_at = time.monotonic() - t0
    watch.wait(timeout=300)
    assert seen_at is not None and seen_at < 1.5, seen_at
    assert {e["episode"] for e in rest if e["event"] == "assessed"} >= {"episode_new"}
