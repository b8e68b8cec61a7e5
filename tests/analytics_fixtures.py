"""Stores filled with known values, and a calibrated simulated task folder, for the
analytics tests."""

from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path
from typing import Any

from dqaf_tui.report import SCHEMA_VERSION
from dqaf_tui.store import Store


class Clock:
    """A settable clock, so that ``first_seen`` and decision times are known."""

    def __init__(self) -> None:
        self.now = datetime(2025, 3, 1, 12, 0).astimezone()

    def __call__(self) -> datetime:
        return self.now

    def tick(self, **delta: float) -> None:
        self.now += timedelta(**delta)


def minimal_report(score: float, major: int, verdict: str, duration: float, *,
                   minor: int = 0, operator: str | None = None, task: str | None = None,
                   evidence: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """A report with only the fields the analytics read."""
    return {"schema_version": SCHEMA_VERSION,
            "episode": {"id": "x", "duration_s": duration, "frames": int(duration * 30),
                        "operator": operator, "task": task},
            "quality": {"score": score, "telemetry_score": score - 0.5},
            "errors": {"major": major, "minor": minor}, "verdict": verdict,
            "evidence": evidence or []}


def add(store: Store, clock: Clock, key: str, report: dict[str, Any] | None, *,
        task: str | None = None, operator: str | None = None,
        decisions: tuple[tuple[str, bool], ...] = (), path: str | None = None) -> int | None:
    """Add one episode (first seen one minute after the previous one), its assessment
    and its decisions ``(action, feedback_shown)``; returns the assessment id."""
    clock.tick(minutes=1)
    store.upsert_episode(key, path or f"/rec/{key}", "fp1:" + key, "unitree_json",
                         task=task, operator=operator)
    aid = None
    if report is not None:
        aid = store.add_assessment(key, report, "fp1:" + key)
    for action, shown in decisions:
        clock.tick(seconds=10)
        store.record_decision(key, action, operator="station", feedback_shown=shown)
    return aid


def known_store(state_dir: Path, clock: Clock) -> Store:
    """The study store of the table and curve tests (values in the tests' comments).

    First-seen order of the ana/pick/feedback episodes is 0002, 0001, 0003: not the
    key order."""
    store = Store.open(state_dir, clock=clock)
    r = minimal_report
    add(store, clock, "pick/episode_0002", r(9.0, 0, "pass", 42.0), task="pick",
        operator="ana", decisions=(("redo", False), ("accept", True)))
    add(store, clock, "pick/episode_0001", r(8.0, 1, "pass", 40.0), task="pick",
        operator="ana", decisions=(("accept", True),))
    add(store, clock, "pick/episode_0003", r(7.0, 4, "fail", 47.0), task="pick",
        operator="ana", decisions=(("redo", True),))
    add(store, clock, "pick/episode_0004", r(6.5, 2, "pass", 50.0), task="pick",
        operator="ana", decisions=(("accept", False),))
    # major 3 but the plan was not completed: the stored verdict says fail
    add(store, clock, "pick/episode_0005", r(5.0, 3, "fail", 30.0), task="pick",
        operator="ana", decisions=(("accept", True), ("undo", True)))
    add(store, clock, "pick/episode_0006", None, task="pick", operator="ana")
    add(store, clock, "pick/experts/episode_0001", r(10.0, 0, "pass", 35.0), task="pick",
        operator="ana", decisions=(("accept", True),))
    add(store, clock, "hand/episode_0001", r(4.0, 5, "fail", 60.0), task="handover")
    add(store, clock, "hand/episode_0002", r(6.0, 1, "pass", 70.0), task="handover")
    add(store, clock, "hand/episode_0003", r(7.0, 0, "pass", 55.0, operator="bob",
                                             task="handover"))
    return store


def simulated_task(out: Path, seed: int = 7) -> Path:
    """A simulated pick task (2 good, 4 bad, 5 experts, no images) with thresholds
    calibrated from its experts, as ``dqaf-tui calibrate`` writes them."""
    from dqaf_tui.cli import main
    from dqaf_tui.simulate import simulate

    result = simulate(out, n_good=2, n_bad=4, n_experts=5, seed=seed, images=False)
    assert main(["calibrate", str(out / "experts"), "--task", str(result.task_file)]) == 0
    return out
