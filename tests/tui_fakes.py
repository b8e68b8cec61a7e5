"""Test doubles for the operator TUI: an engine fed by the test, deterministic reports.

:class:`FakeEngine` has the watch engine's constructor, ``start``/``stop``, ``store``,
``decide`` and ``backends_status``, over a REAL store; the test plays the watcher and
the analysis by calling its helpers, which raise each event from another thread as
the real engine does. :func:`make_assessment` builds a real ``Assessment`` with fixed
values. ``tui/test_fakes.py`` checks the doubles themselves.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from dqaf_tui.events import (
    Alert,
    Assessed,
    Discovered,
    EngineError,
    Event,
    LiveUpdate,
    StateChanged,
)
from dqaf_tui.report import (
    Assessment,
    EpisodeInfo,
    ErrorCounts,
    Evidence,
    FeedbackItem,
    FeedbackWhere,
    Provenance,
    Quality,
    Segment,
    SemanticUpdate,
    ThresholdInfo,
)
from dqaf_tui.store import Store

PLAN = ["Reach the can with the right hand", "Grasp the can", "Lift the can",
        "Put the can back down", "Release it and retract the arm"]
METRICS = ("action_saturation", "ldlj", "gripper_chatter", "static_fraction")
THETA = {"action_saturation": 0.05, "ldlj": 8.0, "gripper_chatter": 1.2,
         "static_fraction": 0.3}


class FixedClock:
    """A store clock that starts now and ticks 1 ms per reading: rows are stamped in
    strictly increasing order however fast the test runs (and still today)."""

    def __init__(self) -> None:
        self.now = datetime.now(UTC)

    def __call__(self) -> datetime:
        self.now += timedelta(milliseconds=1)
        return self.now


class StubSession:
    """What the app reads of a Session: no task file, the operator."""

    def __init__(self, operator: str | None = None) -> None:
        self.task_file: Path | None = None
        self.operator = operator


class FakeEngine:
    """The watch engine's API over a real store, driven by the test."""

    def __init__(self, root: Path, session: Any, state_dir: Path | None = None,
                 on_event: Callable[[Event], None] | None = None,
                 quiet_seconds: float = 5.0, live: bool = True,
                 use_polling: bool = False) -> None:
        self.root, self.session = Path(root), session
        self.store = Store.open(state_dir or self.root / ".dqaf", clock=FixedClock())
        self.on_event = on_event
        self.backends_status = "VLM offline -> kinematic"
        self.started = self.stopped = False
        self.task = "pick_can"

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.stopped = True
        self.store.close()

    def decide(self, key: str, action: str, operator: str, reason: str | None = None,
               feedback_shown: bool = False, assessment_id: int | None = None) -> int:
        if assessment_id is None:
            latest = self.store.latest_assessment(key)
            assessment_id = latest.id if latest else None
        return self.store.record_decision(key, action, operator, task=self.task,
                                          reason=reason, feedback_shown=feedback_shown,
                                          assessment_id=assessment_id)

    # ---- what the watcher and the analysis would do -----------------------------

    def emit(self, event: Event) -> None:
        """Raise ``event`` from another thread, as the real engine's threads do."""
        if self.on_event is not None:
            t = threading.Thread(target=self.on_event, args=(event,))
            t.start()
            t.join()

    def discover(self, key: str, state: str = "recording") -> None:
        path = self.root / key
        self.store.upsert_episode(key, path, f"fp-{key}", "unitree_json", task=self.task,
                                  state=state)
        self.emit(Discovered(key, path=str(path), task=self.task, state=state))

    def set_state(self, key: str, state: str, reason: str | None = None) -> None:
        self.store.set_state(key, state, reason)
        self.emit(StateChanged(key, state=state, reason=reason))

    def live(self, key: str, t: float, progress: float, subtask: int = 1) -> None:
        trace = [(round(x * 0.5, 2), min(progress, x * 0.5 / t * progress))
                 for x in range(1, int(t * 2) + 1)]
        self.emit(LiveUpdate(key, frames=int(t * 30), duration_s=t, progress=progress,
                             subtask=subtask, subtask_name=PLAN[subtask - 1], trace=trace))

    def alert(self, key: str, metric: str, message: str) -> None:
        self.emit(Alert(key, metric=metric, message=message, t_start=4.0, t_end=6.0))

    def assess(self, key: str, assessment: Assessment) -> int:
        aid = self.store.add_assessment(key, assessment.model_dump(mode="json"), f"fp-{key}")
        self.emit(Assessed(key, assessment_id=aid, summary={"score": assessment.quality.score}))
        return aid

    def error(self, key: str | None, message: str) -> None:
        self.emit(EngineError(key, message=message))


def make_assessment(key: str, score: float = 6.4, duration: float = 12.5,
                    chatter: float = 3.1) -> Assessment:
    """A deterministic report: five 2.5 s segments, chatter exceeding in segments 2-3,
    a semantic trace with one backtracking anomaly, two feedback items."""
    n = max(1, round(duration / 2.5))
    segments = []
    for i in range(n):
        chat = chatter if i in (2, 3) else 0.4
        metrics = {"action_saturation": 0.01 * (i + 1), "ldlj": 6.0 + i * 0.5,
                   "gripper_chatter": chat, "static_fraction": 0.1}
        status = {m: "ok" for m in METRICS}
        status["gripper_chatter"] = "exceed" if chat > THETA["gripper_chatter"] else "ok"
        if metrics["ldlj"] > 0.85 * THETA["ldlj"]:
            status["ldlj"] = "near"
        segments.append(Segment(index=i, t_start=i * 2.5, t_end=(i + 1) * 2.5,
                                metrics=metrics, status=status))
    trace = []
    for i in range(1, n + 1):
        sub = min(5, i)
        completion = 60.0 if i != 3 else 20.0
        trace.append(SemanticUpdate(
            t=i * 2.5, progress=100 / 5 * ((sub - 1) + completion / 100), subtask=sub,
            completion=completion, anomaly=i == 3, source="kinematic",
            rationale="the hand re-opens around the can" if i == 3 else "steady approach"))
    evidence = [
        Evidence(id="E1", kind="telemetry", metric="gripper_chatter", value=chatter,
                 threshold=1.2, status="exceed", severity="major", t_start=5.0, t_end=10.0,
                 subtask=2, detail="the right hand opened and closed 8 times"),
        Evidence(id="E2", kind="semantic", metric="backtracking", status="exceed",
                 severity="minor", t_start=5.0, t_end=7.5, subtask=3),
        Evidence(id="E3", kind="telemetry", metric="ldlj", value=7.5, threshold=8.0,
                 status="near", severity="minor", t_start=7.5, t_end=12.5, subtask=4),
    ]
    feedback = [
        FeedbackItem(what="The gripper chattered while grasping the can",
                     where=FeedbackWhere(subtask=2, t_start=5.0, t_end=10.0),
                     change="Close the hand once and hold it closed until the lift",
                     evidence=["E1"], severity="major"),
        FeedbackItem(what="Progress went backwards after the grasp",
                     where=FeedbackWhere(subtask=3, t_start=5.0, t_end=7.5),
                     change="Lift straight up before moving sideways",
                     evidence=["E2"], severity="minor"),
    ]
    return Assessment(
        episode=EpisodeInfo(id=key.rsplit("/", 1)[-1], path=f"/nonexistent/{key}",
                            format="unitree_json", task="pick_can", duration_s=duration,
                            frames=int(duration * 30), fps=30.0, status="complete"),
        quality=Quality(score=score, telemetry_score=score + 0.3),
        metrics={"action_saturation": 0.02, "ldlj": 7.1, "gripper_chatter": 1.9,
                 "static_fraction": 0.1},
        thresholds=ThresholdInfo(source="calibrated", values=dict(THETA),
                                 segment_values=dict(THETA)),
        segments=segments, semantic_trace=trace, evidence=evidence,
        errors=ErrorCounts(major=1, minor=1), verdict="fail" if score < 7 else "pass",
        plan=list(PLAN), plan_completed=False, feedback=feedback,
        provenance=Provenance(version="test", semantic_backend="kinematic"))


async def settle(pilot: Any, rounds: int = 3) -> None:
    """Let posted messages, workers and the refreshes they start run to the end."""
    for _ in range(rounds):
        await pilot.pause()
        await pilot.app.workers.wait_for_complete()
    await pilot.pause()


def make_app(tmp_path: Path, operator: str | None = "ana", root: Path | None = None,
             **kwargs: Any) -> Any:
    """The operator TUI over a FakeEngine whose store lives in ``tmp_path/state``."""
    from dqaf_tui.app import DqafApp
    from dqaf_tui.keymap import LoadedKeymap

    kwargs.setdefault("keys", LoadedKeymap())
    return DqafApp(root or tmp_path / "recordings", StubSession(operator), operator,
                   tmp_path / "state", engine_factory=FakeEngine, **kwargs)
