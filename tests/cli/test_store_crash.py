"""The store survives being killed: a child process writes in a loop and is SIGKILLed
at random moments; after each kill the parent checks the database.

The child prints a line (and flushes) after each commit returns, so every id printed is
one the store promised was written. Its stdout goes to a file, which keeps what was
written before the kill.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dqaf_tui.store import Store

KILLS = 10
SEED = int(os.environ.get("DQAF_CRASH_SEED", "20250301"))

CHILD = r"""
import sys
from dqaf_tui.store import Store

state_dir, tag = sys.argv[1], sys.argv[2]
padding = "x" * 150_000   # a large report keeps the process inside transactions longer
with Store.open(state_dir) as store:
    print("ready", flush=True)
    i = 0
    while True:
        key = f"{tag}/episode_{i:05d}"
        store.upsert_episode(key, "/recordings/" + key, f"fp{i}", "unitree_json",
                             task="pick", operator="ana", state="complete")
        store.set_state(key, "analyzing")
        report = {"schema_version": 1, "i": i, "key": key, "verdict": "pass",
                  "quality": {"score": 7.0}, "padding": padding}
        aid = store.add_assessment(key, report, f"fp{i}")
        print("A", aid, key, flush=True)
        did = store.record_decision(key, "accept" if i % 3 else "redo", "ana",
                                    feedback_shown=True)
        print("D", did, key, flush=True)
        if i % 4 == 3:
            did = store.record_decision(key, "undo", "ana")
            print("D", did, key, flush=True)
        i += 1
"""


def run_and_kill(state_dir: Path, tag: str, out: Path, delay_s: float) -> list[list[str]]:
    """Start a child writing to the store, SIGKILL it ``delay_s`` after it is ready,
    and return the complete lines it printed (split into words)."""
    with open(out, "w") as stdout:
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(state_dir), tag],
                                 stdout=stdout, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 30
    while not out.read_text().startswith("ready\n"):
        assert child.poll() is None, child.stderr.read().decode() if child.stderr else ""
        assert time.monotonic() < deadline, "the child never opened the store"
        time.sleep(0.005)
    time.sleep(delay_s)
    os.kill(child.pid, signal.SIGKILL)
    child.wait(timeout=30)
    stderr = child.stderr.read().decode() if child.stderr else ""
    assert child.returncode == -signal.SIGKILL, f"the child died on its own:\n{stderr}"
    text = out.read_text()
    complete = text[: text.rfind("\n") + 1]   # a line cut by the kill is not a promise
    return [line.split() for line in complete.splitlines()[1:]]


def check(state_dir: Path, decisions: dict[int, str], assessments: dict[int, str]) -> None:
    db = sqlite3.connect(state_dir / "state.db")
    assert db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert db.execute("PRAGMA foreign_key_check").fetchall() == []
    rows = db.execute("""SELECT a.id, a.report, e.key, e.state FROM assessments a
                         JOIN episodes e ON e.id = a.episode_id""").fetchall()
    db.close()
    for _, text, key, state in rows:
        report = json.loads(text)          # never half-written
        assert report["key"] == key and state == "assessed"
    with Store.open(state_dir) as store:
        logged = {d.id: d.episode_key for d in store.decisions()}
        for decision_id, key in decisions.items():
            assert logged.get(decision_id) == key, f"committed decision {decision_id} lost"
        for assessment_id, key in assessments.items():
            row = store.assessment(assessment_id)
            assert row is not None and row.episode_key == key
        interrupted = store.resume()
        assert store.episodes(state="analyzing") == []
        for key in interrupted:
            assert store.latest_assessment(key) is None
            assert store.episode(key).state == "complete"   # type: ignore[union-attr]


@pytest.mark.slow
def test_kills_at_random_moments_lose_no_committed_work(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    state_dir = tmp_path / "state"
    decisions: dict[int, str] = {}
    assessments: dict[int, str] = {}
    for kill in range(KILLS):
        lines = run_and_kill(state_dir, f"run{kill}", tmp_path / f"child{kill}.out",
                             rng.uniform(0.020, 0.200))
        for kind, row_id, key in lines:
            (decisions if kind == "D" else assessments)[int(row_id)] = key
        check(state_dir, decisions, assessments)
    # The kills must have landed while work was going on, or nothing was tested.
    assert len(decisions) >= KILLS and len(assessments) >= KILLS, (
        f"seed {SEED}: only {len(decisions)} decisions, {len(assessments)} assessments")
