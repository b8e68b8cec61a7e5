"""The strongest check of ``export --lerobot``: LeRobot's own ``LeRobotDataset`` loads the
export and reads every frame, video frames included (``bench/check_lerobot_load.py``),
for v3.0 directly and for v2.1 through LeRobot's v2.1 -> v3.0 converter.

``lerobot`` pulls in torch, so it lives in environments of their own: the Python named
by ``DQAF_LEROBOT_PYTHON`` (default ``/work/lerobot-venv/bin/python``, lerobot 0.4,
which reads v3.0 and converts v2.1) and, for a direct v2.1 load, the one named by
``DQAF_LEROBOT21_PYTHON`` (default ``/work/lerobot03-venv/bin/python``, lerobot 0.3).
Without one, its case skips, saying so."""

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
PYTHONS = {
    "lerobot 0.4": Path(os.environ.get("DQAF_LEROBOT_PYTHON", "/work/lerobot-venv/bin/python")),
    "lerobot 0.3": Path(os.environ.get("DQAF_LEROBOT21_PYTHON",
                                       "/work/lerobot03-venv/bin/python")),
}
EXPECTED = {"lerobot 0.4": ("v3.0 loaded by lerobot as v3.0", "v2.1 loaded by lerobot as v3.0"),
            "lerobot 0.3": ("v3.0: skipped", "v2.1 loaded by lerobot as v2.1")}

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def exports(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """Two accepted, trimmed episodes of the raw sample as v3.0 and as v2.1."""
    tmp = tmp_path_factory.mktemp("exports")
    state = tmp / "state"
    assert main(["export", str(SAMPLE), "--state-dir", str(state), "--no-vlm",
                 "--out", str(tmp / "m.jsonl")]) == 0
    with Store.open(state) as store:
        for key in ("episode_0002", "episode_0006"):
            store.record_decision(key, "accept", operator="ana")
    outs = []
    for version in ("3.0", "2.1"):
        out = tmp / f"v{version}"
        assert main(["export", str(SAMPLE), "--state-dir", str(state), "--no-vlm",
                     "--accepted", "--trim-idle", "--lerobot", str(out),
                     "--lerobot-version", version]) == 0
        assert len(json.loads((out / "meta" / "dqaf_manifest.json").read_text())["kept"]) == 2
        outs.append(str(out))
    return outs


@pytest.mark.parametrize("which", sorted(PYTHONS))
def test_lerobot_loads_every_frame(request: pytest.FixtureRequest, tmp_path: Path,
                                   which: str) -> None:
    python = PYTHONS[which]
    if not python.is_file():
        pytest.skip(f"no Python with {which} at {python} (see bench/check_lerobot_load.py "
                    "for the environment)")
    exports: list[str] = request.getfixturevalue("exports")
    done = subprocess.run([str(python), str(SCRIPT), *exports], capture_output=True,
                          text=True, timeout=900, cwd=tmp_path)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    lines = [x for x in done.stdout.splitlines() if x.startswith(tuple(exports))]
    assert len(lines) == 2, done.stdout
    for line, want in zip(lines, EXPECTED[which], strict=True):
        assert want in line and (line.endswith(": OK") or "skipped" in line), line
