"""The watcher on a full disk: a real SQLite store on a real, tiny file system.

The state folder lives on a 4 MB tmpfs mounted for the test (root only: skipped
otherwise) that is filled to the last byte with a file, so SQLite's own writes fail
with ``database or disk is full``; deleting the file gives the space back. The
recordings are elsewhere and written by the simulator while the engine runs.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from waiting import Events, wait_for

from dqaf_tui.errors import DqafError
from dqaf_tui.events import Assessed, EngineError
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.session import Session
from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.store import Store
from dqaf_tui.watch.engine import Engine

TASK = "pick can"


class TinyDisk:
    """A mounted tmpfs that can be filled and emptied."""

    def __init__(self, mount: Path) -> None:
        self.mount = mount
        self.filler = mount / "filler"

    def fill(self) -> None:
        try:
            with open(self.filler, "ab", buffering=0) as f:
                while True:
                    f.write(b"\0" * 16384)
        except OSError:
            pass
        for k in range(1000):  # the last few bytes, in smaller pieces
            try:
                with open(self.mount / f"crumb{k}", "wb", buffering=0) as f:
                    f.write(b"\0" * 512)
            except OSError:
                break

    def free(self) -> None:
        for p in self.mount.glob("crumb*"):
            p.unlink()
        self.filler.unlink(missing_ok=True)


@pytest.fixture
def disk(tmp_path: Path) -> Iterator[TinyDisk]:
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mount = tmp_path / "fs"
    mount.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mount)],
                          capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield TinyDisk(mount)
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("template") / TASK
    simulate(out, n_good=0, n_bad=0, n_experts=1, seed=11, images=False)
    return out


def recordings(tmp_path: Path, template: Path) -> Path:
    root = tmp_path / "rec"
    shutil.copytree(template, root / TASK)
    return root


def new_takes(root: Path, seeds: range) -> list[str]:
    keys = []
    for s in seeds:
        key = f"{TASK}/episode_{s:04d}"
        write_episode(EpisodeSpec(seed=s, images=False, duration=2.0), root / key)
        keys.append(key)
    return keys


def test_the_worker_survives_a_full_disk_and_catches_up_when_space_returns(
        tmp_path: Path, template: Path, disk: TinyDisk) -> None:
    root = recordings(tmp_path, template)
    events = Events()
    engine = Engine(root, Session(), state_dir=disk.mount / "state", on_event=events,
                    quiet_seconds=1.0)
    engine.start()
    try:
        assert wait_for(engine.idle, 60)
        before = len(events.of(Assessed))
        disk.fill()
        keys = new_takes(root, range(1, 4))
        assert wait_for(lambda: any("database or disk is full" in e.message
                                    for e in events.of(EngineError)), 30)
        time.sleep(2.0)  # several retries while full
        assert all(t.is_alive() for t in engine._threads)
        assert not engine.idle()
        assert len(events.of(Assessed)) == before  # nothing could be stored
        errors_while_full = len(events.of(EngineError))
        assert errors_while_full <= 4  # said once per outage, not once per retry or tick
        disk.free()
        assert wait_for(engine.idle, 60)
        stored = {e.episode for e in events.of(Assessed)}
        assert set(keys) <= stored
        for key in keys:
            assert engine.store.episode(key).state == "assessed"
        # and the watcher goes on as before: a take written now is assessed
        (later,) = new_takes(root, range(9, 10))
        assert wait_for(lambda: later in {e.episode for e in events.of(Assessed)}, 30)
    finally:
        engine.stop()


def test_an_assessment_that_cannot_be_stored_is_given_up_so_the_engine_goes_idle(
        tmp_path: Path, template: Path, disk: TinyDisk) -> None:
    root = recordings(tmp_path, template)
    events = Events()
    engine = Engine(root, Session(), state_dir=disk.mount / "state", on_event=events,
                    quiet_seconds=1.0, store_retry_seconds=1.5, rescan_seconds=0.5)
    engine.start()
    try:
        assert wait_for(engine.idle, 60)
        disk.fill()
        (key,) = new_takes(root, range(1, 2))
        assert wait_for(lambda: any("could not be stored" in e.message
                                    for e in events.of(EngineError)), 30)
        assert wait_for(engine.idle, 10)  # idle although the disk is still full
        time.sleep(1.5)  # rescans do not queue it again and again
        assert engine.idle()
        assert key not in {e.episode for e in events.of(Assessed)}
    finally:
        engine.stop()
        disk.free()
    with Store.open(disk.mount / "state") as store:  # the next start assesses it
        assert store.needs_analysis(key, fingerprint(root / key))


def test_a_store_that_cannot_be_opened_on_a_full_disk_is_a_one_line_error(
        tmp_path: Path, template: Path, disk: TinyDisk) -> None:
    root = recordings(tmp_path, template)
    disk.fill()
    with pytest.raises(DqafError) as err:
        Engine(root, Session(), state_dir=disk.mount / "state")
    assert "\n" not in str(err.value) and "full" in str(err.value)


def test_headless_watch_exits_when_idle_after_the_disk_was_full(
        tmp_path: Path, template: Path, disk: TinyDisk) -> None:
    root = recordings(tmp_path, template)
    out = tmp_path / "out.jsonl"
    cmd = [sys.executable, "-m", "dqaf_tui", "watch", str(root), "--headless", "--no-vlm",
           "--quiet-seconds", "1", "--state-dir", str(disk.mount / "state"),
           "--exit-when-idle", "3"]
    with open(out, "wb") as f:
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.DEVNULL)

    def lines() -> list[dict]:
        return [json.loads(x) for x in out.read_text().splitlines() if x.strip()]

    try:  # the backlog (the expert takes) is assessed; then the disk fills
        assert wait_for(lambda: any(e["event"] == "assessed" for e in lines()), 60)
        disk.fill()
        keys = new_takes(root, range(1, 3))
        assert wait_for(lambda: any(e["event"] == "error" and "full" in e["message"]
                                    for e in lines()), 30)
        time.sleep(3.5)
        assert proc.poll() is None  # waiting for space: neither idle nor dead
        disk.free()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        disk.free()
    assert proc.returncode == 0
    assessed = {e["episode"] for e in lines() if e["event"] == "assessed"}
    assert set(keys) <= assessed
