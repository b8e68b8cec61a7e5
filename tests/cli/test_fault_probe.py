"""Hostile trees and concurrent processes against the real commands (``python -m
dqaf_tui ...`` as processes, real files, real SQLite): a second watcher, a folder name
that is not UTF-8, a renamed task folder, symbolic links out of the tree, a huge
data.json."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from read_only import read_only_command

from dqaf_tui.store import Store

pytestmark = pytest.mark.slow

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"
BAD_NAME = os.fsdecode(b"ep\xff")


def dqaf(*argv: str | Path, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "dqaf_tui", *map(str, argv)],
                          capture_output=True, text=True, timeout=timeout,
                          errors="backslashreplace")


def events(stdout: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in stdout.splitlines() if line.strip()]


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    """Three sample episodes and the sample task file, no state folder."""
    root = tmp_path / "D"
    root.mkdir()
    for name in ("episode_0001", "episode_0002", "episode_0003"):
        shutil.copytree(SAMPLE / name, root / name, copy_function=shutil.copy2)
    shutil.copy2(SAMPLE / "task.toml", root / "task.toml")
    return root


# ---- one watcher per state folder -------------------------------------------------
def test_a_second_watcher_on_one_state_folder_is_refused(tree: Path, tmp_path: Path) -> None:
    state = tmp_path / "state"
    first = subprocess.Popen(
        [sys.executable, "-m", "dqaf_tui", "watch", str(tree), "--headless", "--no-vlm",
         "--state-dir", str(state)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert first.stdout is not None
        first.stdout.readline()  # its first event: it is watching
        second = dqaf("watch", tree, "--headless", "--no-vlm", "--state-dir", state,
                      "--exit-when-idle", "1", timeout=60)
        assert second.returncode == 1 and second.stdout == ""
        assert f"another dqaf-tui watch (pid {first.pid})" in second.stderr
        assert "Traceback" not in second.stderr
    finally:
        first.send_signal(signal.SIGTERM)
        first.communicate(timeout=60)
    assert first.returncode == 0
    again = dqaf("watch", tree, "--headless", "--no-vlm", "--state-dir", state,
                 "--exit-when-idle", "1", timeout=120)
    assert again.returncode == 0, again.stderr


# ---- a folder name that is not UTF-8 ------------------------------------------------
def _bad_folder(tree: Path, name: bytes = b"ep\xff") -> Path:
    bad = Path(os.fsdecode(os.fsencode(tree) + b"/" + name))
    bad.mkdir()
    shutil.copy2(tree / "episode_0001" / "data.json", bad / "data.json")
    return bad


def test_analyze_export_and_report_skip_a_name_that_is_not_utf8(tree: Path) -> None:
    _bad_folder(tree)
    named = "the name 'ep\\udcff' is not valid UTF-8: not read (rename it to assess it)"
    out = dqaf("analyze", tree, "--json", "--no-vlm")
    assert out.returncode == 1 and "Traceback" not in out.stderr
    lines = events(out.stdout)
    assert [r["episode"]["id"] for r in lines] == ["episode_0001", "episode_0002",
                                                  "episode_0003", "ep\\udcff"]
    assert named in lines[3]["error"] and all("error" not in r for r in lines[:3])
    for command in (["export"], ["report", "--json"]):
        out = dqaf(*command, tree, "--no-vlm")
        assert out.returncode == 1 and "Traceback" not in out.stderr, out.stderr
        named_lines = [line for line in out.stderr.splitlines() if "ep\\udcff" in line]
        assert len(named_lines) == 1, out.stderr  # one named error
    export = dqaf("export", tree, "--no-vlm")
    assert {json.loads(line)["key"] for line in export.stdout.splitlines()} == {
        "episode_0001", "episode_0002", "episode_0003"}


def test_watch_skips_a_name_that_is_not_utf8_at_start_and_while_watching(
        tree: Path, tmp_path: Path) -> None:
    _bad_folder(tree)
    state = tmp_path / "state"
    watcher = subprocess.Popen(
        [sys.executable, "-m", "dqaf_tui", "watch", str(tree), "--headless", "--no-vlm",
         "--state-dir", str(state), "--exit-when-idle", "4", "--quiet-seconds", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert watcher.stdout is not None
    seen = [json.loads(watcher.stdout.readline())]
    _bad_folder(tree, b"ep2\xfe")  # appears while watching
    rest, err = watcher.communicate(timeout=180)
    seen += events(rest)
    assert watcher.returncode == 0 and "Traceback" not in err, err
    assessed = {e["episode"] for e in seen if e["event"] == "assessed"}
    assert assessed == {"episode_0001", "episode_0002", "episode_0003"}
    assert not [e for e in seen if e["event"] == "error" and "watch loop" in e["message"]]
    log = (state / "dqaf.log").read_text(errors="backslashreplace")
    assert log.count("folder name 'ep\\udcff' is not valid UTF-8") == 1
    assert "Traceback" not in log


# ---- a renamed task folder ----------------------------------------------------------
def test_decisions_follow_a_renamed_folder_and_nothing_is_assessed_again(
        tree: Path, tmp_path: Path) -> None:
    root = tmp_path / "R"
    shutil.move(tree, root / "task")
    first = dqaf("export", root, "--no-vlm")
    assert first.returncode == 0, first.stderr
    with Store.open(root / ".dqaf") as store:
        for key in ("task/episode_0001", "task/episode_0002", "task/episode_0003"):
            store.record_decision(key, "accept", "ana", feedback_shown=True)
        assessments = [len(store.assessment_history(e.key)) for e in store.episodes()]
    (root / "task").rename(root / "task renamed")
    out = dqaf("export", root, "--accepted", "--no-vlm")
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert sorted(r["key"] for r in rows) == ["task renamed/episode_0001",
                                              "task renamed/episode_0002",
                                              "task renamed/episode_0003"]
    assert all(r["decision"] == "accept" and r["decision_stale"] is False for r in rows)
    assert all(r["path"].startswith(str(root / "task renamed")) for r in rows)
    with Store.open(root / ".dqaf") as store:
        assert len(store.episodes()) == 3  # the old keys are gone, not orphaned
        assert [len(store.assessment_history(e.key)) for e in store.episodes()] == assessments


# ---- symbolic links out of DIR ------------------------------------------------------
def test_links_out_of_dir_are_not_followed_and_no_content_is_echoed(
        tree: Path, tmp_path: Path) -> None:
    outside = tmp_path / "outside"
    shutil.copytree(tree / "episode_0003", outside / "episode_0099")
    (tree / "ext_dir").symlink_to(outside, target_is_directory=True)
    secret = tmp_path / "passwd"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n" * 50)
    (tree / "episode_0002" / "data.json").unlink()
    (tree / "episode_0002" / "data.json").symlink_to(secret)
    out = dqaf("analyze", tree, "--json", "--no-vlm")
    assert out.returncode == 1
    lines = events(out.stdout)
    assert [r["episode"]["id"] for r in lines] == ["episode_0001", "episode_0002",
                                                  "episode_0003", "ext_dir"]
    assert "symbolic link out of" in lines[1]["error"] and "ext_dir" in lines[3]["error"]
    assert "root:x" not in out.stdout + out.stderr
    export = dqaf("export", tree, "--no-vlm")
    assert "episode_0099" not in export.stdout and "root:x" not in export.stderr


# ---- a 2 GB data.json ---------------------------------------------------------------
def _address_space(limit: int) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def test_watch_refuses_a_2gb_data_json_at_once_and_assesses_the_rest(
        tree: Path, tmp_path: Path) -> None:
    big = tree / "episode_0009"
    big.mkdir()
    (big / "data.json").write_text('{"info": {"image": {"fps": 30}}, "text": {}, "data": [\n')
    os.truncate(big / "data.json", 2 * 10**9)  # sparse: no disk, no time
    state = tmp_path / "state"
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "dqaf_tui", "watch", str(tree), "--headless", "--no-vlm",
         "--state-dir", str(state), "--exit-when-idle", "1", "--quiet-seconds", "1"],
        capture_output=True, text=True, timeout=180,
        preexec_fn=lambda: _address_space(4 * 2**30))  # reading it whole took 5.8 GB
    elapsed = time.monotonic() - t0
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    seen = events(proc.stdout)
    assert {e["episode"] for e in seen if e["event"] == "assessed"} == {
        "episode_0001", "episode_0002", "episode_0003"}
    (failed,) = [e for e in seen if e["event"] == "state" and e["state"] == "failed"]
    assert failed["episode"] == "episode_0009"
    assert "is 1.9 GiB, more than the 256 MiB a recording may hold" in failed["reason"]
    assert elapsed < 60


# ---- a read-only state folder (an archived copy) ------------------------------------
def test_export_reads_a_read_only_state_folder(tree: Path) -> None:
    first = dqaf("export", tree, "--no-vlm")
    assert first.returncode == 0, first.stderr
    state = tree / ".dqaf"
    state.chmod(0o555)
    try:
        out = subprocess.run(read_only_command(state, [
            sys.executable, "-m", "dqaf_tui", "export", str(tree), "--no-vlm"]),
            capture_output=True, text=True, timeout=120)
    finally:
        state.chmod(0o755)
    assert out.returncode == 0, out.stderr
    assert out.stdout == first.stdout  # the same manifest, read without writing
    assert "not a usable" not in out.stderr and "Traceback" not in out.stderr
    assert "3 of 3 assessed episodes listed" in out.stderr
