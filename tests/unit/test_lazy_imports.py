"""Start-up imports only what the command line needs.

Each case runs the ``dqaf-tui`` program in a fresh interpreter and lists the heavy
libraries it loaded. A library imported at the top of any module on a command's path
(a command module, the pipeline, a reader) shows up here and fails the test: the
TUI's Textual, OpenCV, PyAV, the model client, MCAP and matplotlib are loaded by the
code that uses them, when it does; pyarrow only for the formats stored in Parquet.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fixtures_writers import G1_INSPIRE, synthetic_episode, write_lerobot, write_mcap

ROOT = Path(__file__).resolve().parents[2]
RAW_EPISODE = ROOT / "sample_episodes" / "pick_can" / "episode_0001"
HEAVY = ("textual", "matplotlib", "cv2", "av", "ollama", "mcap", "mcap_ros2", "pyarrow",
         "numpy", "pydantic", "httpx", "PIL", "pyarrow.parquet", "pyarrow.fs",
         "multiprocessing")
#: What reading a LeRobot episode's rows in one process does without: pyarrow's
#: filesystem layer (S3, GCS, TLS) that ``pyarrow.parquet`` loads, and the worker pool's.
NOT_FOR_ONE_PROCESS = {"pyarrow.parquet", "pyarrow.fs", "multiprocessing"}
NEVER = {"textual", "matplotlib", "cv2", "av", "ollama", "mcap", "mcap_ros2", "httpx"}

# Runs one command line as the program does (``cli.main``), its output discarded, then
# prints the heavy libraries loaded and the exit status as JSON on the real stdout.
_PROBE = """
import json, os, sys
from dqaf_tui.cli import main
real = os.dup(1)
os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
try:
    status = main(sys.argv[2:])
except SystemExit as e:
    status = e.code
sys.stdout.flush()
os.dup2(real, 1)
heavy = json.loads(sys.argv[1])
print(json.dumps({"status": status,
                  "loaded": sorted(m for m in heavy if m in sys.modules)}))
"""


def loaded(*argv: str) -> set[str]:
    """The :data:`HEAVY` libraries a fresh ``dqaf-tui ARGV...`` loaded (it must succeed)."""
    p = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(HEAVY), *argv],
                       capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["status"] == 0, (argv, p.stderr[-2000:])
    return set(out["loaded"])


def test_version_loads_no_library_at_all() -> None:
    got = loaded("--version")
    assert got == set(), got


def test_the_version_program_prints_its_version() -> None:
    p = subprocess.run([sys.executable, "-m", "dqaf_tui", "--version"], capture_output=True,
                       text=True, timeout=60)
    assert p.returncode == 0 and p.stdout.startswith("dqaf-tui ")


def test_help_builds_every_command_without_their_heavy_libraries() -> None:
    """``--help`` imports every command module: none of them may load a heavy library
    at import time."""
    got = loaded("--help")
    assert not got & (NEVER | {"pyarrow"}), got


def test_analyze_of_a_raw_episode_loads_neither_pyarrow_nor_media_libraries() -> None:
    """The recorder's JPEGs are there, but an assessment without a model decodes none."""
    assert (RAW_EPISODE / "data.json").is_file() and any((RAW_EPISODE / "colors").iterdir())
    got = loaded("analyze", str(RAW_EPISODE), "--json", "--no-vlm")
    assert "numpy" in got  # the probe sees what was imported
    assert not got & (NEVER | {"pyarrow"}), got


def test_analyze_of_a_lerobot_episode_without_video_loads_pyarrow_only(tmp_path: Path,
                                                                       ) -> None:
    root = write_lerobot(tmp_path / "ds", [synthetic_episode(n=90, seed=1)])
    got = loaded("analyze", str(root), "--json", "--no-vlm")
    assert "pyarrow" in got
    assert not got & (NEVER | NOT_FOR_ONE_PROCESS), got


def test_analyze_of_many_lerobot_episodes_in_one_process_loads_no_worker_pool(
        tmp_path: Path) -> None:
    """``--jobs 1`` over a dataset big enough for workers: no pool, no ``multiprocessing``,
    and no ``pyarrow.parquet`` either; the default jobs do fork workers."""
    root = write_lerobot(tmp_path / "ds", [synthetic_episode(n=60, seed=i) for i in range(8)])
    got = loaded("analyze", str(root), "--json", "--no-vlm", "--jobs", "1")
    assert "pyarrow" in got
    assert not got & (NEVER | NOT_FOR_ONE_PROCESS), got
    assert "multiprocessing" in loaded("analyze", str(root), "--json", "--no-vlm", "--jobs", "2")


def test_analyze_of_a_lerobot_episode_with_video_adds_pyav(tmp_path: Path) -> None:
    root = write_lerobot(tmp_path / "ds", [synthetic_episode(n=90, seed=1)],
                         video_episodes=(0,))
    got = loaded("analyze", str(root), "--json", "--no-vlm")
    assert {"pyarrow", "av"} <= got
    assert not got & (NEVER - {"av"}), got


@pytest.mark.parametrize("encoding", ["cdr", "json"])
def test_analyze_of_an_mcap_file_loads_mcap_but_not_pyarrow(tmp_path: Path,
                                                            encoding: str) -> None:
    path = write_mcap(tmp_path / "ep.mcap", synthetic_episode(n=90, seed=2),
                      G1_INSPIRE.joint_names, encoding=encoding)  # type: ignore[arg-type]
    got = loaded("analyze", str(path), "--json", "--no-vlm")
    assert "mcap" in got
    assert not got & (NEVER - {"mcap", "mcap_ros2"} | {"pyarrow"}), got


def test_each_command_parses_alone_and_help_lists_them_all() -> None:
    """A command line that names its command builds that command's parser only: its
    own help must still be there, and the full help must list every command."""
    from dqaf_tui.cli import COMMANDS, build_parser, commands_needed

    assert commands_needed(["report", "--json"]) == ["report"]
    assert commands_needed(["--version"]) == []
    assert commands_needed(["--help"]) is None and commands_needed([]) is None
    full = build_parser().format_help()
    for name in COMMANDS:
        assert f"    {name}" in full
        p = subprocess.run([sys.executable, "-m", "dqaf_tui", name, "--help"],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 0 and p.stdout.startswith(f"usage: dqaf-tui {name} "), p.stderr
