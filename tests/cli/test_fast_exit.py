"""The program's fast exit (``runtime.exit_process``): after ``analyze`` the process ends
without the interpreter's teardown, its output and files whole, its exit status and
exit handlers kept; any other command, or a thread still running, exits as usual."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EPISODE = ROOT / "sample_episodes" / "pick_can" / "episode_0001"

# The program as its console script runs it, with an exit handler and an object whose
# finalizer only the interpreter's teardown runs.
_PROGRAM = """
import atexit, sys
atexit.register(lambda: print("exit handler ran", file=sys.stderr, flush=True))
class Torn:
    def __del__(self):
        print("torn down", file=sys.stderr, flush=True)
keep = Torn()
sys.argv = ["dqaf-tui", *sys.argv[1:]]
from dqaf_tui.cli import program
program()
"""


def _run(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", _PROGRAM, *argv], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)


def test_analyze_ends_at_once_with_its_output_status_and_handlers(tmp_path: Path) -> None:
    out = tmp_path / "reports"
    p = _run("analyze", str(EPISODE), "--json", "--no-vlm", "--out", str(out))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["episode"]["id"] == "episode_0001"
    assert json.loads((out / "episode_0001.json").read_text())["verdict"] in ("pass", "fail")
    assert "exit handler ran" in p.stderr
    assert "torn down" not in p.stderr


def test_analyze_that_fails_an_episode_keeps_its_status(tmp_path: Path) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "data.json").write_text("{not json")
    p = _run("analyze", str(bad), "--json", "--no-vlm")
    assert p.returncode == 1
    assert '"error"' in p.stdout and "exit handler ran" in p.stderr
    assert "torn down" not in p.stderr


def test_other_commands_and_usage_errors_exit_as_usual() -> None:
    p = _run("--version")
    assert p.returncode == 0 and p.stdout.startswith("dqaf-tui ")
    assert "exit handler ran" in p.stderr and "torn down" in p.stderr
    p = _run("analyze", "--jobs", "x", str(EPISODE))
    assert p.returncode == 2 and "torn down" in p.stderr


def test_a_thread_still_running_is_waited_for() -> None:
    code = """
import sys, threading, time
from dqaf_tui import runtime
def late():
    time.sleep(0.3)
    print("thread finished", flush=True)
threading.Thread(target=late).start()
runtime.allow_fast_exit()
runtime.exit_process(3)
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=60, cwd=ROOT)
    assert p.returncode == 3 and p.stdout == "thread finished\n"
