"""The store against hostile files and several processes, on real SQLite files: a
negative layout version, damaged pages, a read-only folder, a moved folder, a second
watcher, claims on episodes."""

from __future__ import annotations

import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from read_only import read_only_command

from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.report import SCHEMA_VERSION
from dqaf_tui.store import Store, StoreError
from dqaf_tui.store.locks import AlreadyWatched

REPORT = {"schema_version": SCHEMA_VERSION, "quality": {"score": 7.0}, "verdict": "pass",
          "errors": {"major": 0, "minor": 1}}


def _episode(folder: Path, n: int) -> Path:
    """A folder with a data.json and two images: what the fingerprint covers."""
    (folder / "colors").mkdir(parents=True)
    (folder / "data.json").write_text('{"info": {}, "data": []}' + " " * n)
    for i in range(2):
        (folder / "colors" / f"{i:06d}_color_0.jpg").write_bytes(b"\xff\xd8" * (n + i + 1))
    return folder


def _assessed(store: Store, root: Path, key: str) -> int:
    path = root / key
    fp = fingerprint(path)
    store.upsert_episode(key, path, fp, "unitree_json", task="pick", state="complete")
    return store.add_assessment(key, REPORT, fp)


# ---- layout versions and damage ---------------------------------------------------
def test_a_negative_layout_version_is_refused_untouched(tmp_path: Path) -> None:
    Store.open(tmp_path).close()
    sqlite3.connect(tmp_path / "state.db").execute("PRAGMA user_version = -1")
    before = (tmp_path / "state.db").read_bytes()
    with pytest.raises(StoreError, match=r"layout version -1, which no dqaf-tui writes"):
        Store.open(tmp_path)
    assert (tmp_path / "state.db").read_bytes() == before


def test_damaged_pages_give_one_store_error_at_any_call(tmp_path: Path) -> None:
    with Store.open(tmp_path) as store:
        for i in range(300):
            store.upsert_episode(f"t/e{i}", f"/r/t/e{i}", f"fp{i}", "unitree_json",
                                 task="x" * 200)
    db = tmp_path / "state.db"
    size = db.stat().st_size
    with open(db, "r+b") as f:  # everything but the header page: random bytes
        f.seek(4096)
        f.write(random.Random(1).randbytes(size - 4096))
    damage = r"state database is damaged \(database disk image is malformed\).*keep a copy"
    with pytest.raises(StoreError, match=damage), Store.open(tmp_path) as store:
        store.episodes()


# ---- read-only --------------------------------------------------------------------
READ_ONLY_CHILD = r"""
import sys
from dqaf_tui.store import Store, StoreError
with Store.open(sys.argv[1]) as store:
    print("read_only", store.read_only)
    print("keys", [e.key for e in store.episodes()])
    print("decision", store.current_decision("t/e1").action)
    try:
        store.record_decision("t/e1", "redo", "bob")
    except StoreError as e:
        print("write:", e)
"""


def test_a_read_only_state_folder_is_read_and_refuses_writes(tmp_path: Path) -> None:
    state = tmp_path / "state"
    with Store.open(state) as store:
        store.upsert_episode("t/e1", "/r/t/e1", "fp", "unitree_json")
        store.add_assessment("t/e1", REPORT, "fp")
        store.record_decision("t/e1", "accept", "ana")
    state.chmod(0o555)
    (state / "state.db").chmod(0o444)
    before = (state / "state.db").read_bytes()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    try:
        out = subprocess.run(
            read_only_command(state, [sys.executable, "-c", READ_ONLY_CHILD, str(state)]),
            env=env, capture_output=True, text=True, timeout=60)
    finally:
        state.chmod(0o755)
    assert out.returncode == 0, out.stderr
    assert "read_only True" in out.stdout and "keys ['t/e1']" in out.stdout
    assert "decision accept" in out.stdout
    assert "write: " in out.stdout and "read-only" in out.stdout
    assert "not a usable" not in out.stdout + out.stderr
    assert (state / "state.db").read_bytes() == before
    assert sorted(p.name for p in state.iterdir()) == ["state.db"]


# ---- a moved folder ---------------------------------------------------------------
def test_a_renamed_folder_keeps_its_rows_assessments_and_decisions(tmp_path: Path) -> None:
    root = tmp_path / "D"
    for i in range(3):
        _episode(root / "task" / f"episode_{i}", 10 + i)
    with Store.open(tmp_path / "state") as store:
        ids = {i: _assessed(store, root, f"task/episode_{i}") for i in range(3)}
        store.record_decision("task/episode_0", "accept", "ana")
        store.record_decision("task/episode_1", "redo", "ana")
    (root / "task").rename(root / "task renamed")
    with Store.open(tmp_path / "state") as store:
        row = store.episode("task renamed/episode_0")
        assert row is not None and row.path == str(root / "task renamed" / "episode_0")
        assert store.episode("task/episode_0") is None
        latest = store.latest_assessment("task renamed/episode_0")
        assert latest is not None and latest.id == ids[0]
        assert not store.needs_analysis("task renamed/episode_0",
                                        fingerprint(root / "task renamed" / "episode_0"))
        decision = store.current_decision("task renamed/episode_0")
        assert decision is not None and decision.action == "accept"
        assert decision.assessment_id == latest.id  # not stale
        # the watcher's way: upsert with the fingerprint it computed
        fp = fingerprint(root / "task renamed" / "episode_1")
        again = store.upsert_episode("task renamed/episode_1",
                                     root / "task renamed" / "episode_1", fp, "unitree_json")
        assert again.state == "assessed"
        assert [d.action for d in store.decisions("task renamed/episode_1")] == ["redo"]
        assert len(store.episodes()) == 3


def test_a_copy_whose_original_still_exists_is_a_new_episode(tmp_path: Path) -> None:
    root = tmp_path / "D"
    _episode(root / "a" / "episode_0", 5)
    with Store.open(tmp_path / "state") as store:
        _assessed(store, root, "a/episode_0")
        shutil.copytree(root / "a", root / "b", copy_function=shutil.copy2)
        (root / "b" / "episode_0" / "colors").touch()  # copytree sets folder times last
        assert fingerprint(root / "b" / "episode_0") == fingerprint(root / "a" / "episode_0")
        assert store.episode("b/episode_0") is None      # a/episode_0 is still there
        shutil.copytree(root / "a", root / "c", copy_function=shutil.copy2)
        shutil.rmtree(root / "a")
        # two folders now hold that content, one gone row: b/ and c/ each could be it,
        # the first one asked takes it, the other is new
        assert store.episode("b/episode_0") is not None
        assert store.episode("c/episode_0") is None


def test_two_gone_rows_with_one_content_are_not_guessed(tmp_path: Path) -> None:
    root = tmp_path / "D"
    _episode(root / "a" / "episode_0", 5)
    with Store.open(tmp_path / "state") as store:
        _assessed(store, root, "a/episode_0")
        shutil.copytree(root / "a", root / "b", copy_function=shutil.copy2)
        store.upsert_episode("b/episode_0", root / "b" / "episode_0",
                             store.episode("a/episode_0").fingerprint, "unitree_json")
        shutil.move(root / "a", root / "x")
        shutil.rmtree(root / "b")
        assert store.episode("x/episode_0") is None


def test_a_folder_with_other_content_is_not_relinked(tmp_path: Path) -> None:
    root = tmp_path / "D"
    _episode(root / "a" / "episode_0", 5)
    with Store.open(tmp_path / "state") as store:
        _assessed(store, root, "a/episode_0")
        shutil.rmtree(root / "a")
        _episode(root / "b" / "episode_0", 6)
        assert store.episode("b/episode_0") is None
        assert store.episode("a/episode_0") is not None


# ---- one watcher per state folder -------------------------------------------------
HOLDER = r"""
import sys, time
from dqaf_tui.store import Store
store = Store.open(sys.argv[1], watch_lock=True)
print("holding", flush=True)
time.sleep(600)
"""


def _holder(state: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    child = subprocess.Popen([sys.executable, "-c", HOLDER, str(state)], env=env,
                             stdout=subprocess.PIPE, text=True)
    assert child.stdout is not None and child.stdout.readline().strip() == "holding"
    return child


def test_a_second_watcher_is_refused_until_the_first_ends(tmp_path: Path) -> None:
    with Store.open(tmp_path, watch_lock=True):
        with pytest.raises(AlreadyWatched, match=rf"another dqaf-tui watch \(pid "
                                                 rf"{os.getpid()}\)"):
            Store.open(tmp_path, watch_lock=True)
        with Store.open(tmp_path) as reader:  # batch commands do not need the lock
            assert reader.episodes() == []
    Store.open(tmp_path, watch_lock=True).close()  # released by close()


def test_the_watcher_lock_goes_with_a_killed_process(tmp_path: Path) -> None:
    child = _holder(tmp_path)
    try:
        with pytest.raises(AlreadyWatched, match=rf"pid {child.pid}"):
            Store.open(tmp_path, watch_lock=True)
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
    Store.open(tmp_path, watch_lock=True).close()


# ---- claims -----------------------------------------------------------------------
CLAIMER = r"""
import sys, time
from dqaf_tui.store import Store
store = Store.open(sys.argv[1])
claim = store.claim(sys.argv[2])
print("claimed" if claim else "refused", flush=True)
time.sleep(600)
"""


def test_a_claim_excludes_others_and_goes_with_its_process(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    child = subprocess.Popen([sys.executable, "-c", CLAIMER, str(tmp_path), "t/e1"],
                             env=env, stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "claimed"
        with Store.open(tmp_path) as store:
            assert store.is_claimed("t/e1") and not store.is_claimed("t/e2")
            assert store.claim("t/e1") is None
            assert store.claim("t/e1", wait_s=0.3) is None
            other = store.claim("t/e2")
            assert other is not None
            other.release()
            child.send_signal(signal.SIGKILL)
            child.wait(timeout=30)
            mine = store.claim("t/e1", wait_s=5)
            assert mine is not None and store.is_claimed("t/e1")
            with mine, Store.open(tmp_path) as second:  # another Store, same process
                assert second.claim("t/e1") is None
            assert not store.is_claimed("t/e1")
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=30)
