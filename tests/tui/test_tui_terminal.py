"""``dqaf-tui watch`` in a real terminal (tmux): what the operator's screen holds once
the start-up backlog has settled.

Pilot reads Textual's widget tree, not the terminal, so it cannot see paint that stayed
on screen after its widget left (Textual left expired toasts painted for minutes when
a dozen of them outgrew an 80x24 screen, see ``dqaf_tui.screens.toasts``). Here the
shipped samples (13 finished recordings) are watched in a tmux pane, the pane's text
is read with ``capture-pane``, and once the backlog's one summary has come and gone
the screen must hold no notification, a whole header and a whole status bar and
footer; and the screen must not change when the terminal is resized away and back
(which repaints every cell): nothing stale was left on it. Then the oldest take is
opened: its header keeps the decision, its footer every key, and at 120x40 the
per-step traces and both camera frames' captions (the operator's, the expert's) are
on the screen; at 80x24 the evidence, the segment rows and the frames' captions.

Needs tmux (``apt-get install -y tmux``); skipped with that reason when it is absent.
The tmux server is private to each test (``-L``) and killed at its end.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

PROJECT = Path(__file__).resolve().parents[2]
SAMPLES = PROJECT / "sample_episodes"
SUMMARY = "13 episodes found and assessed: n/p to step, enter to open"
TOAST_WORDS = ("episodes found", "is assessed", "opens it", "to step")

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("tmux") is None,
                       reason="tmux is not installed (apt-get install -y tmux): the "
                              "real-terminal test drives watch in a tmux pane"),
]


class Pane:
    """One tmux session on a private server, running one command."""

    def __init__(self, name: str, width: int, height: int) -> None:
        self.socket, self.width, self.height = name, width, height

    def tmux(self, *args: str) -> str:
        out = subprocess.run(["tmux", "-L", self.socket, *args], capture_output=True,
                             text=True, timeout=20, check=True)
        return out.stdout

    def start(self, command: list[str], env: dict[str, str]) -> None:
        """Run ``command`` in a new pane of this size. Without ``COLUMNS``/``LINES``
        (pytest sets them, and the terminal size Textual reads prefers them to the
        terminal's own), so the app follows the pane's size."""
        command = ["env", "-u", "COLUMNS", "-u", "LINES", *command]
        self.tmux("-f", "/dev/null", "new-session", "-d", "-s", "t", "-x", str(self.width),
                  "-y", str(self.height), "-c", str(PROJECT),
                  *(a for key, value in env.items() for a in ("-e", f"{key}={value}")),
                  " ".join(_quote(a) for a in command))

    def lines(self) -> list[str]:
        return self.tmux("capture-pane", "-p", "-t", "t").split("\n")[:self.height]

    def text(self) -> str:
        return "\n".join(self.lines())

    def resize(self, width: int, height: int) -> None:
        self.tmux("resize-window", "-t", "t", "-x", str(width), "-y", str(height))

    def stop(self) -> None:
        subprocess.run(["tmux", "-L", self.socket, "kill-server"], capture_output=True,
                       timeout=20, check=False)


def _quote(arg: str) -> str:
    return "'" + arg.replace("'", "'\\''") + "'"


def wait_until(pred: Callable[[], bool], timeout: float, every: float = 0.25) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(every)
    return pred()


FLOOD_APP = '''
import threading, time
from textual.app import App
from textual.containers import VerticalScroll
from textual.screen import Screen
from textual.widgets import Static
from dqaf_tui.screens.toasts import ToastSweeper

class Page(Screen):
    def compose(self):
        with VerticalScroll():
            for i in range(60):
                yield Static(f"row {i} " + "y" * 60)

class Flood(App):
    def on_mount(self):
        ToastSweeper(self)
        self.push_screen(Page())
        threading.Thread(target=self.flood, daemon=True).start()

    def flood(self):  # more toasts than fit, one after the other, as a busy engine raises them
        for i in range(12):
            time.sleep(0.15)
            self.call_from_thread(self.notify, f"toast number {i} of the flood", timeout=3)

Flood().run()
'''


def test_a_flood_of_toasts_leaves_nothing_painted(tmp_path: Path) -> None:
    """More toasts than the screen holds, raised one after the other: once they expired,
    none is left painted (Textual alone leaves most of them; the sweeper repaints)."""
    script = tmp_path / "flood.py"
    script.write_text(FLOOD_APP)
    pane = Pane(f"dqaf-test-{os.getpid()}-flood", 80, 24)
    pane.start([sys.executable, str(script)], {"PYTHONPATH": str(PROJECT)})
    try:
        assert wait_until(lambda: "toast number 11" in pane.text(), 30), pane.text()
        assert wait_until(lambda: "toast number" not in pane.text(), 15), (
            "toasts stayed painted after they expired:\n" + pane.text())
        assert all(line.startswith("row ") for line in pane.lines()), pane.text()
    finally:
        pane.stop()


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_watch_settles_into_a_clean_screen(tmp_path: Path, size: tuple[int, int]) -> None:
    width, height = size
    root = tmp_path / "recordings"
    shutil.copytree(SAMPLES, root)
    pane = Pane(f"dqaf-test-{os.getpid()}-{width}x{height}", width, height)
    env = {"DQAF_TUI_CONFIG": str(tmp_path / "no-config.toml"), "PYTHONPATH": str(PROJECT)}
    pane.start([sys.executable, "-m", "dqaf_tui", "watch", str(root), "--no-vlm",
                "--operator", "demo", "--state-dir", str(tmp_path / "state")], env)
    seen: list[str] = []

    def look(pred: Callable[[str], bool]) -> Callable[[], bool]:
        def check() -> bool:
            seen.append(pane.text())
            return pred(seen[-1])
        return check

    try:
        summary = look(lambda text: "episodes found" in " ".join(text.split()))
        assert wait_until(summary, 120), "no summary of the backlog:\n" + seen[-1]
        shown = " ".join(seen[-1].replace("▌", " ").split())
        assert SUMMARY in shown, seen[-1]
        gone = look(lambda text: not any(w in text for w in TOAST_WORDS))
        assert wait_until(gone, 30), "the summary stayed on screen:\n" + seen[-1]
        time.sleep(1.5)  # past the toast sweeper's next look, and any late paint
        settled = pane.lines()

        everything = "\n".join(seen)
        assert "is assessed" not in everything, "a backlog episode was announced alone"
        assert max(text.count("episodes found") for text in seen) == 1
        text = "\n".join(settled)
        assert not any(w in text for w in TOAST_WORDS), text
        title, header, status, footer = settled[0], settled[1], settled[-2], settled[-1]
        assert "Queue · 13 episodes · sorted by newest first" in title, title
        columns = ["episode", "state", "dur", "score", "verdict", "decision"]
        if width >= 100:  # narrower, the task and the counts give way to the decision
            columns += ["task", "M/m"]
        for column in columns:
            assert column in header.split(), header
        assert status.split()[:6] == ["demo", "·", "today", "✓0", "↻0", "│"], status
        assert "kinematic (models off)" in status, status
        assert footer.split()[:4] == ["⏎", "Open", "a", "Accept"], footer
        assert "Quit" in footer and "f1 Help" in footer, footer
        assert footer.rstrip().endswith("^p Commands"), footer
        rows = [line for line in settled if "episode_00" in line]
        assert len(rows) == 13 and all("assessed" in row for row in rows), text
        assert all("rec" not in row.split() for row in rows)

        # A resize away and back repaints every cell: a clean screen stays the same.
        pane.resize(width + 7, height + 3)
        assert wait_until(lambda: pane.lines() != settled, 30), "no resize:\n" + pane.text()
        pane.resize(width, height)
        assert wait_until(lambda: pane.lines() == settled, 30), (
            "the screen changed when it was repainted (stale paint):\nbefore:\n"
            + text + "\nafter:\n" + pane.text())

        pane.tmux("send-keys", "-t", "t", "End", "Enter")  # the oldest: a stall, a major
        drawn = look(lambda text: "operator" in text and "expert" in text
                     and text.count("color_0 at") == 2
                     and "loading" not in text and "reading" not in text)
        assert wait_until(drawn, 120), "the episode screen did not draw:\n" + seen[-1]
        time.sleep(1.0)
        episode = pane.lines()
        screen = "\n".join(episode)
        head, footer = episode[0], episode[-1]
        assert head.split()[0] == "pick_can/episode_0001" and "undecided" in head, head
        assert "PASS, 1 thing to fix" in head, head
        assert "f1 Help" in footer and footer.rstrip().endswith("^p Commands"), footer
        assert not any(w in screen for w in TOAST_WORDS), screen
        parts = ["Feedback", "Evidence", "Telemetry per segment", "saturation",
                 "jerk ldlj", "chatter", "pauses", "operator", "expert"]
        if width >= 110:
            assert head.rstrip().endswith("18.2 s"), head
            parts += ["Semantic progress", "Telemetry per step", "arm speed", "still <",
                      "right hand closure", "band ", "joint-limit margin", "jerk log10",
                      "color_0 at 2.6 s (matched)", "color_0 at 7.4 s"]
        for part in parts:
            assert part in screen, f"{part!r} is not on the first screen:\n{screen}"
        if width < 110:  # the captions: the frames begin on the first screen
            assert screen.count("color_0 at") == 2, screen
    finally:
        pane.stop()
