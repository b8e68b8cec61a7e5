"""The strongest check of ``export --lerobot``: LeRobot's own ``LeRobotDataset`` loads the
export and reads every frame, video frames included (``bench/check_lerobot_load.py``),
for v3.0 directly and for v2.1 through LeRobot's v2.1 -> v3.0 converter.

``lerobot`` pulls in torch, so it lives in an environment of its own: the Python named
by ``DQAF_LEROBOT_PYTHON`` (default ``/work/lerobot-venv/bin/python``). Without it the
test skips, saying so."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from dqaf_tui.cli import main
from dqaf_tui.store import Store

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "sample_episodes" / "pick_can"
SCRIPT = REPO / "bench" / "check_lerobot_load.py"
PYTHON = Path(os.environ.get("DQAF_LEROBOT_PYTHON", "/work/lerobot-venv/bin/python"))

pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    not PYTHON.is_file(), reason=f"no Python with lerobot at {PYTHON} (set "
    "DQAF_LEROBOT_PYTHON; see bench/check_lerobot_load.py for the environment)")]


def test_lerobot_loads_every_frame(tmp_path: Path) -> None:
    state = tmp_path / "state"
    assert main(["export", str(SAMPLE), "--state-dir", str(state), "--no-vlm",
                 "--out", str(tmp_path / "m.jsonl")]) == 0
    with Store.open(state) as store:
        for key in ("episode_0002", "episode_0006"):
            store.record_decision(key, "accept", operator="ana")
    outs = []
    for version in ("3.0", "2.1"):
        out = tmp_path / f"v{version}"
        assert main(["export", str(SAMPLE), "--state-dir", str(state), "--no-vlm",
                     "--accepted", "--trim-idle", "--lerobot", str(out),
                     "--lerobot-version", version]) == 0
        assert len(json.loads((out / "meta" / "dqaf_manifest.json").read_text())["kept"]) == 2
        outs.append(str(out))
    done = subprocess.run([str(PYTHON), str(SCRIPT), *outs], capture_output=True, text=True,
                          timeout=900, cwd=tmp_path)
    lines = [x for x in done.stdout.splitlines() if x.startswith(str(tmp_path))]
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert len(lines) == 2 and all(x.endswith(": OK") for x in lines), lines
    assert "v3.0 loaded" in lines[0] and "v2.1 loaded" in lines[1]
