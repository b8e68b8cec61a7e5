"""One line, never a traceback: ``analyze --out`` where no folder can be made, and an
interrupt that comes while a command is still loading its modules."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dqaf_tui.cli import main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


def test_out_under_a_file_is_a_usage_error(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "afile").write_text("x")
    status = main(["analyze", str(SAMPLE / "episode_0001"), "--no-vlm",
                   "--out", str(tmp_path / "afile" / "sub")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.strip().splitlines() == [
        f"dqaf-tui: error: --out {tmp_path / 'afile' / 'sub'}: cannot make the folder "
        "(Not a directory)"]


@pytest.mark.parametrize("after_s", [0.15, 0.3])
def test_an_interrupt_while_starting_exits_130_in_one_line(tmp_path: Path,
                                                           after_s: float) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "dqaf_tui", "watch", str(SAMPLE), "--no-vlm", "--headless",
         "--state-dir", str(tmp_path / "state")],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    # 130: interrupted in our code; -SIGINT: so early that Python's own handler was not
    # installed yet (the default action ends the process, printing nothing)
    assert proc.returncode in (0, 130, -signal.SIGINT), (proc.returncode, err)
