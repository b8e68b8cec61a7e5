"""The headless watcher survives being killed: SIGKILL at random moments, restart, finish.

Episodes are written into the watched folder while the watcher runs (some at the
recording rate, some at once), decisions are recorded from this process while it
runs, and the watcher (``python -m dqaf_tui watch --headless``) is killed: once right
after it announced an analysis (so mid-analysis for sure), then ``KILLS`` times a
random 0.3-2.5 s after its engine started (its first event line); it is started again
after each kill. A last run goes to idle; then every episode must be assessed exactly
once from its final content (or failed with a reason, for the broken ones), the
database intact, every decision still there, and the recordings byte for byte what the
writer wrote. ``DQAF_WATCH_CRASH_SEED`` changes the kill times.

Feedback is written by the loopback model server (``ollama_server.py``) answering after
``FEEDBACK_S``: each analysis then lasts about as long as with a model, so kills land
inside analyses, not only between them. Progress stays kinematic (no vision model).
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from ollama_server import TEXT, FakeOllama, feedback_answer

from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.report import Assessment
from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.store import Store, episode_key
from dqaf_tui.watch.discovery import scan
from dqaf_tui.watch.provisional import is_provisional

pytestmark = pytest.mark.slow

KILLS = 5
FEEDBACK_S = 0.6
SEED = int(os.environ.get("DQAF_WATCH_CRASH_SEED", "20260114"))
TASK = "pick can"
BROKEN = {f"{TASK}/episode_0090": "holds no complete frame",  # data.json is not JSON
          f"{TASK}/episode_0091": "no data.json appeared"}  # JPEG folder, never a data.json
ABORTED, ABORTED_FRAMES = f"{TASK}/episode_0092", 40
# written while the watcher runs: (folder, seed, seconds of motion, at the recording rate)
LIVE = [("episode_0100", 31, 2.5, True), ("episode_0101", 32, 2.0, False),
        ("episode_0102", 33, 3.0, True), ("episode_0103", 34, 2.0, True),
        ("episode_0104", 35, 2.0, False)]


def watch_cmd(root: Path, state: Path, host: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "dqaf_tui", "watch", str(root), "--headless",
            "--ollama-host", host, "--llm-model", "llm-test", "--quiet-seconds", "1.5",
            "--state-dir", str(state), *extra]


def checksums(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def events(text: str, killed: bool) -> list[dict]:
    """The event lines; a killed process may have left its last line half written."""
    lines = text.splitlines()
    if killed and lines and not text.endswith("\n"):
        lines = lines[:-1]
    return [json.loads(line) for line in lines]


def write_aborted(folder: Path) -> None:
    """A recorder that died after ``ABORTED_FRAMES`` frames: data.json is unterminated."""
    w = RecorderWriter(folder, fps=30.0)
    w.create()
    arm = [0.1, 0.2, 0.0, 0.5, 0.0, 0.0, 0.0]
    for i in range(ABORTED_FRAMES):
        q = {"left_arm": arm, "right_arm": [a + 0.003 * i for a in arm],
             "left_ee": [1.0] * 6, "right_ee": [1.0] * 6}
        w.add(q, q)


def write_live(task_dir: Path, frames: dict[str, int]) -> None:
    for folder, seed, seconds, realtime in LIVE:
        time.sleep(0.6)
        sim = write_episode(EpisodeSpec(seed=seed, images=False, duration=seconds),
                            task_dir / folder, realtime=realtime)
        frames[f"{TASK}/{folder}"] = sim.n_frames


def record_decisions(state: Path, rng: random.Random, done: dict[int, tuple]) -> None:
    """Decide on up to two assessed, undecided episodes (and undo one now and then)."""
    with Store.open(state) as store:
        decided = {d[0] for d in done.values()}
        todo = [r.key for r in store.episodes(state="assessed") if r.key not in decided]
        for key in rng.sample(todo, min(2, len(todo))):
            action = rng.choice(["accept", "redo"])
            latest = store.latest_assessment(key)
            assert latest is not None
            did = store.record_decision(key, action, "ana", reason=f"kill test {action}")
            done[did] = (key, action, latest.id)
            if rng.random() < 0.3:
                uid = store.record_decision(key, "undo", "ana")
                done[uid] = (key, "undo", latest.id)


def wait_for_line(proc: subprocess.Popen, out: Path, text: str, timeout: float = 60) -> None:
    end = time.monotonic() + timeout
    while text not in out.read_text():
        assert proc.poll() is None, f"the watcher exited early ({proc.returncode})"
        assert time.monotonic() < end, f"the watcher never printed {text!r}"
        time.sleep(0.02)


def start_and_kill(cmd: list[str], out: Path, delay: float | None,
                   decide: Callable[[], None]) -> list[dict]:
    """Run the watcher until ``delay`` s after its first event (None: until it starts an
    analysis), deciding meanwhile, then SIGKILL it; returns the events it printed."""
    err = out.with_suffix(".err")
    with open(out, "w") as stdout, open(err, "w") as stderr:
        proc = subprocess.Popen(cmd, stdout=stdout, stderr=stderr)
    try:
        if delay is None:
            wait_for_line(proc, out, '"state":"analyzing"')
        else:
            wait_for_line(proc, out, '"event"')  # the engine has started
            time.sleep(delay / 2)
            decide()
            time.sleep(delay / 2)
        assert proc.poll() is None, f"the watcher died on its own ({proc.returncode})"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert "Traceback" not in err.read_text(), err.read_text()
    return events(out.read_text(), killed=True)


def test_watcher_killed_at_random_moments_loses_and_corrupts_nothing(tmp_path: Path) -> None:
    t_start = time.monotonic()
    root, state, logs = tmp_path / "recordings", tmp_path / "state", tmp_path / "logs"
    logs.mkdir()
    task_dir = root / TASK
    simulate(task_dir, n_good=3, n_bad=2, n_experts=1, seed=SEED % 1000, images=False)
    frames = {episode_key(root, d): len(json.loads((d / "data.json").read_bytes())["data"])
              for d in scan(root)}
    (task_dir / "episode_0090").mkdir()
    (task_dir / "episode_0090" / "data.json").write_text("this is not a recording")
    (task_dir / "episode_0091" / "colors").mkdir(parents=True)
    write_aborted(root / ABORTED)
    frames[ABORTED] = ABORTED_FRAMES
    written = checksums(root)

    rng = random.Random(SEED)
    delays = [rng.uniform(0.3, 2.5) for _ in range(KILLS)]
    decide_rng = random.Random(SEED + 1)
    decisions: dict[int, tuple] = {}
    with FakeOllama(models={"llm-test:latest": list(TEXT)}, answer=feedback_answer,
                    delay=FEEDBACK_S) as server:
        cmd = watch_cmd(root, state, server.host)
        first = start_and_kill(cmd, logs / "directed.jsonl", None, lambda: None)
        (cut,) = [e["episode"] for e in first if e.get("state") == "analyzing"]
        writer = threading.Thread(target=write_live, args=(task_dir, frames), daemon=True)
        writer.start()
        seen: list[dict] = []
        for k, delay in enumerate(delays):
            seen += start_and_kill(cmd, logs / f"run{k}.jsonl", delay,
                                   lambda: record_decisions(state, decide_rng, decisions))
        writer.join(timeout=60)
        assert not writer.is_alive()
        record_decisions(state, decide_rng, decisions)
        final = subprocess.run([*cmd, "--exit-when-idle", "1.5"], capture_output=True,
                               text=True, timeout=90)
    assert final.returncode == 0, final.stderr
    assert "Traceback" not in final.stderr, final.stderr
    last = events(final.stdout, killed=False)
    resumed = [e["episode"] for e in seen + last
               if e["event"] == "state" and e.get("reason") == "resumed after a restart"]
    assert resumed[0] == cut, "the analysis cut by the first kill was not resumed"
    print(f"{KILLS + 1} kills, {len(decisions)} decisions, {len(resumed)} analyses resumed, "
          f"{time.monotonic() - t_start:.1f} s")

    # the recordings: exactly the writer's bytes, nothing added (the store is outside)
    for folder, seed, seconds, _ in LIVE:
        expected = tmp_path / "expected" / folder
        write_episode(EpisodeSpec(seed=seed, images=False, duration=seconds), expected)
        written.update({f"{TASK}/{folder}/{name}": digest
                        for name, digest in checksums(expected).items()})
    assert checksums(root) == written, "the watcher changed the recordings"
    shutil.rmtree(tmp_path / "expected")

    keys = {episode_key(root, d): d for d in scan(root)}
    assert set(keys) == set(frames) | set(BROKEN)
    with Store.open(state) as store:
        rows = {r.key: r for r in store.episodes()}
        assert set(rows) == set(keys)
        for key, row in rows.items():
            history = store.assessment_history(key)
            if key in BROKEN:
                assert row.state == "failed", (key, row.state)
                assert BROKEN[key] in (row.failure_reason or ""), (key, row.failure_reason)
                assert history == []
                continue
            assert row.state == "assessed", (key, row.state)
            # a take recorded while watching may also hold its provisional assessment,
            # stored before the final one (watch.provisional): one final assessment each
            final = [h for h in history if not is_provisional(h.report)]
            assert len(final) == 1, f"{key} analyzed {len(final)} times"
            assert history[-1] is final[0], f"{key}: a provisional assessment is the latest"
            assert final[0].fingerprint == fingerprint(keys[key]) == row.fingerprint, key
            report = final[0].report
            assert report["episode"]["frames"] == frames[key], key
            assert report["episode"]["status"] == ("aborted" if key == ABORTED
                                                   else "complete"), key
            # the model wrote every item that cites evidence (the positive summary
            # of a take with nothing over a threshold is the template's, by contract)
            cited = {f["source"] for f in report["feedback"] if f["evidence"]}
            assert cited <= {"llm"} and "llm" in {f["source"] for f in report["feedback"]}, key
        log = {d.id: d for d in store.decisions()}
    assert decisions, "no decision was recorded between the kills"
    assert len(log) == len(decisions)
    for did, (key, action, aid) in decisions.items():
        d = log[did]
        assert (d.episode_key, d.action.value, d.assessment_id) == (key, action, aid)

    with sqlite3.connect(state / "state.db") as conn:
        assert conn.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
        assert conn.execute("PRAGMA foreign_key_check").fetchall() == []
        for (text,) in conn.execute("SELECT report FROM assessments"):
            Assessment.model_validate(json.loads(text))
