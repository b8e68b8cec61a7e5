"""``dqaf-tui watch --headless`` as a real process on real recorder folders.

The command is started with ``python -m dqaf_tui watch ROOT --headless --no-vlm`` and
its stdout is read as the JSON-lines event stream scripts consume. The recordings are
simulated task folders (``simulate(..., images=False)``); the store lives outside the
recordings (``--state-dir``), so the recordings tree can be checksummed byte for byte.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import pytest
from recorder_fixtures import recorder_died_long_ago

from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.store import Store

pytestmark = pytest.mark.slow


def watch_cmd(root: Path, state: Path, idle_s: float = 1.0, *extra: str,
              quiet_s: float = 1.0) -> list[str]:
    return [sys.executable, "-m", "dqaf_tui", "watch", str(root), "--headless", "--no-vlm",
            "--exit-when-idle", str(idle_s), "--quiet-seconds", str(quiet_s),
            "--state-dir", str(state), *extra]


def parse_events(stdout: str) -> list[dict[str, Any]]:
    """Every stdout line as an event object; fails on a line that is not one."""
    events = []
    for line in stdout.splitlines():
        obj = json.loads(line)
        assert isinstance(obj, dict), line
        assert {"event", "episode", "time"} <= obj.keys(), line
        assert isinstance(obj["event"], str) and obj["event"], line
        assert obj["episode"] is None or isinstance(obj["episode"], str), line
        assert isinstance(obj["time"], float) and abs(obj["time"] - time.time()) < 600, line
        events.append(obj)
    return events


@dataclass
class Run:
    returncode: int
    events: list[dict[str, Any]]
    stderr: str

    def of(self, kind: str, key: str | None = None) -> list[dict[str, Any]]:
        return [e for e in self.events if e["event"] == kind
                and (key is None or e["episode"] == key)]


def run_watch(root: Path, state: Path, *extra: str, timeout: float = 90.0,
              quiet_s: float = 1.0) -> Run:
    proc = subprocess.run(watch_cmd(root, state, 1.0, *extra, quiet_s=quiet_s),
                          capture_output=True, timeout=timeout, text=True)
    return Run(proc.returncode, parse_events(proc.stdout), proc.stderr)


def checksums(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root``, by relative path."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def episode_keys(root: Path) -> set[str]:
    return {p.parent.relative_to(root).as_posix() for p in root.rglob("data.json")}


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("template") / "task"
    simulate(out, n_good=2, n_bad=1, n_experts=1, seed=21, images=False)
    return out


@pytest.mark.parametrize("task_folder", ["pick_can", "pick cube"])
def test_headless_assesses_every_episode_once_and_leaves_recordings_alone(
        tmp_path: Path, template: Path, task_folder: str) -> None:
    root = tmp_path / "recordings"
    shutil.copytree(template, root / task_folder)
    keys = episode_keys(root)
    assert len(keys) == 4 and all(k.startswith(f"{task_folder}/") for k in keys)
    before = checksums(root)
    state = tmp_path / "state"

    first = run_watch(root, state)
    assert first.returncode == 0, first.stderr
    assert "Traceback" not in first.stderr, first.stderr
    assert {e["episode"] for e in first.events if e["episode"] is not None} == keys
    for key in keys:
        kinds = [e["event"] for e in first.events if e["episode"] == key]
        assert kinds.count("discovered") == 1 and kinds.count("assessed") == 1, (key, kinds)
        assert kinds.index("discovered") < kinds.index("assessed"), (key, kinds)
        (done,) = first.of("assessed", key)
        assert isinstance(done["assessment_id"], int)
        assert {"score", "verdict", "major", "minor"} <= done["summary"].keys()
    assert not first.of("error"), first.of("error")
    with Store.open(state) as store:
        for key in keys:
            row = store.episode(key)
            assert row is not None and row.state == "assessed", (key, row)
            assert len(store.assessment_history(key)) == 1, key

    second = run_watch(root, state)
    assert second.returncode == 0, second.stderr
    assert "Traceback" not in second.stderr, second.stderr
    assert second.of("assessed") == [], "an unchanged, assessed episode was analyzed again"
    assert not [e for e in second.of("state") if e["state"] == "analyzing"]
    assert {e["episode"] for e in second.of("discovered")} == keys
    assert {e["state"] for e in second.of("discovered")} == {"assessed"}
    with Store.open(state) as store:
        assert all(len(store.assessment_history(k)) == 1 for k in keys)
    assert checksums(root) == before, "the watcher modified the recordings"


def test_finished_recordings_found_at_start_are_discovered_not_recording(
        tmp_path: Path, template: Path) -> None:
    """The backlog is queued: ``discovered``, then how each recording ended."""
    root = tmp_path / "recordings"
    shutil.copytree(template, root / "pick_can")
    keys = episode_keys(root)
    run = run_watch(root, tmp_path / "state")
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    assert {e["episode"] for e in run.of("discovered")} == keys
    assert {e["state"] for e in run.of("discovered")} == {"discovered"}, run.of("discovered")
    for key in keys:
        states = [e["state"] for e in run.of("state", key)]
        assert states == ["complete", "analyzing"], (key, states)
    assert not [e for e in run.events if e.get("state") == "recording"]


def _task_folder(root: Path, template: Path) -> Path:
    """The task file and the expert demos only: no operator episode yet."""
    task_dir = root / "pick cube"
    task_dir.mkdir(parents=True)
    shutil.copy(template / "task.toml", task_dir / "task.toml")
    shutil.copytree(template / "experts", task_dir / "experts")
    return task_dir


def test_an_unterminated_episode_quiet_since_long_is_aborted_at_start(
        tmp_path: Path, template: Path) -> None:
    """A recorder that died an hour ago: the watcher needs no new quiet period."""
    root = tmp_path / "recordings"
    folder = _task_folder(root, template) / "episode_0007"
    recorder_died_long_ago(folder)
    run = run_watch(root, tmp_path / "state", quiet_s=20.0, timeout=60)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    key = "pick cube/episode_0007"
    (found,) = run.of("discovered", key)
    (aborted,) = [e for e in run.of("state", key) if e["state"] == "aborted"]
    assert aborted["time"] - found["time"] < 5.0, "waited for another quiet period"
    assert len(run.of("assessed", key)) == 1
    with Store.open(tmp_path / "state") as store:
        report = store.latest_assessment(key)
        assert report is not None and report.report["episode"]["status"] == "aborted"
        assert report.report["episode"]["frames"] == 45


@dataclass
class LiveWatch:
    """A watcher process whose stdout lines are collected as they arrive."""

    proc: subprocess.Popen[str]
    lines: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def pump(self, stream: IO[str]) -> None:
        for line in stream:
            with self.lock:
                self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if any(text in line for line in self.lines):
                    return True
            if self.proc.poll() is not None:
                return False
            time.sleep(0.05)
        return False


@pytest.mark.parametrize("live", [True, False], ids=["live", "no-live"])
def test_an_episode_recorded_while_watching_is_followed_then_assessed(
        tmp_path: Path, template: Path, live: bool) -> None:
    root = tmp_path / "recordings"
    _task_folder(root, template)
    state = tmp_path / "state"
    extra = () if live else ("--no-live",)
    err = tmp_path / "stderr.txt"
    with open(err, "w") as stderr_file:
        proc = subprocess.Popen(watch_cmd(root, state, 4.0, *extra), stdout=subprocess.PIPE,
                                stderr=stderr_file, text=True)
    w = LiveWatch(proc)
    pump = threading.Thread(target=w.pump, args=(proc.stdout,), daemon=True)
    pump.start()
    key = "pick cube/episode_0001"
    try:
        assert w.wait_for('"event":"assessed"', 60), w.lines  # the expert: now waiting
        sim = write_episode(EpisodeSpec(seed=5, images=False, duration=4.0),
                            root / key, realtime=True)
        finished = time.time()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    pump.join(timeout=5)
    stderr = err.read_text()
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr, stderr
    events = parse_events("\n".join(w.lines))
    mine = [e for e in events if e["episode"] == key]
    states = [e["state"] for e in mine if e["event"] == "state"]
    assert states == ["recording", "complete", "analyzing"], states
    kinds = [e["event"] for e in mine]
    assert kinds[0] == "discovered" and kinds[-1] == "assessed", kinds
    assert kinds.count("assessed") == 1
    (done,) = [e for e in mine if e["event"] == "assessed"]
    assert done["time"] >= finished - 0.05, "assessed before the recording ended"
    lives = [e for e in mine if e["event"] == "live"]
    if live:
        assert len(lives) >= 3, kinds
        assert sum(e["time"] < finished for e in lives) >= 3, "live updates while recording"
        frames = [e["frames"] for e in lives]
        assert frames == sorted(frames) and frames[-1] > frames[0]
        assert all(0 < e["frames"] <= sim.n_frames for e in lives)
    else:
        assert lives == []
    with Store.open(state) as store:
        report = store.latest_assessment(key)
        assert report is not None and report.report["episode"]["frames"] == sim.n_frames
        assert report.report["episode"]["status"] == "complete"
