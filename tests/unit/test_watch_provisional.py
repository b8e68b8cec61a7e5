"""Provisional-then-final assessment of a take recorded while watching, with model stages.

A real recorder folder (the simulator writing the recorder's bytes at the recording
rate, head-camera JPEGs, a task with a captioned expert reference) is watched by the
headless engine with the loopback model server (``ollama_server.py``) answering each
VLM call after ``VLM_S`` and the feedback call after ``FEEDBACK_S``. The server's
answers are scripted: this proves the engine's scheduling and bookkeeping, not a model.
"""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from ollama_server import FakeOllama, feedback_answer
from watched_task import TASK, captioned_task

from dqaf_tui.events import Assessed, Event
from dqaf_tui.session import ModelOptions, Session
from dqaf_tui.simulate import EpisodeSpec, write_episode
from dqaf_tui.watch.engine import Engine
from dqaf_tui.watch.provisional import is_provisional

VLM_S, FEEDBACK_S = 0.4, 1.5
KEY = f"{TASK}/episode_0001"
NOW_T = re.compile(r"now \(t = ([0-9.]+) s\)")


def progress_answer(req: dict[str, Any], duration: float, drop_at_end: bool) -> str:
    """Progress that follows the clip's time through the plan; with ``drop_at_end``,
    the update at the episode's end says the first step has not begun (a regression
    the kinematic stand-in does not show)."""
    n = len(req["format"]["properties"]["subtask"]["enum"])
    t = float(NOW_T.search(req["messages"][-1]["content"]).group(1))  # type: ignore[union-attr]
    if drop_at_end and t >= duration - 0.2:
        return json.dumps({"subtask": 1, "completion": 0, "rationale": "back at the start",
                           "anomaly": True})
    pos = min(0.999, t / duration) * n
    return json.dumps({"subtask": 1 + int(pos), "completion": int(100 * (pos % 1)),
                       "rationale": f"step {1 + int(pos)}", "anomaly": False})


class Events:
    def __init__(self) -> None:
        self.items: list[Event] = []
        self.cond = threading.Condition()
        self.engine: Engine | None = None
        self.decided: list[tuple[int, int]] = []  # (decision id, assessment id on screen)

    def __call__(self, e: Event) -> None:
        if isinstance(e, Assessed) and e.provisional and self.engine is not None:
            # the operator decides the moment the provisional assessment is shown
            self.decided.append((self.engine.decide(KEY, "accept", "ana"), e.assessment_id))
        with self.cond:
            self.items.append(e)
            self.cond.notify_all()

    def assessed(self) -> list[Assessed]:
        with self.cond:
            return [e for e in self.items if isinstance(e, Assessed) and e.episode == KEY]

    def wait_final(self, timeout: float = 60.0) -> None:
        with self.cond:
            assert self.cond.wait_for(
                lambda: any(not e.provisional for e in self.assessed()), timeout)


@pytest.fixture(scope="module")
def task_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return captioned_task(tmp_path_factory.mktemp("task"))


def run_take(tmp_path: Path, task_file: Path, drop_at_end: bool, events: Events,
             ) -> tuple[Engine, FakeOllama, float]:
    """Record a 4 s take while the engine watches; returns the running engine and the
    server (both stopped by the caller) and the wall time the take ended."""
    spec = EpisodeSpec(seed=7, duration=4.0, cameras=("color_0",))
    duration = (round(4.0 * 30) - 1) / 30.0

    def answer(req: dict[str, Any]) -> str:
        if req["model"].startswith("vlm-test"):
            return progress_answer(req, duration, drop_at_end)
        return feedback_answer(req)

    server = FakeOllama(answer=answer, delay=lambda req: VLM_S if req["model"].startswith(
        "vlm-test") else FEEDBACK_S)
    server.__enter__()
    root = tmp_path / "rec"
    (root / TASK).mkdir(parents=True)
    models = ModelOptions(enabled=True, host=server.host, vlm_model="vlm-test",
                          llm_model="llm-test")
    engine = Engine(root, Session(task_file=task_file, models=models),
                    state_dir=tmp_path / "state", on_event=events, quiet_seconds=2.0)
    events.engine = engine
    engine.start()
    write_episode(spec, root / KEY, realtime=True)
    ended = time.time()
    events.wait_final()
    return engine, server, ended


def test_provisional_first_then_final_replaces_it_and_both_are_stored(
        tmp_path: Path, task_file: Path) -> None:
    events = Events()
    engine, server, ended = run_take(tmp_path, task_file, False, events)
    try:
        prov, final = events.assessed()
        assert prov.provisional and not final.provisional
        assert prov.time < final.time and prov.assessment_id != final.assessment_id
        assert prov.summary["provisional"] is True and final.summary["provisional"] is False
        # the provisional one did not wait for the model; the final one did
        assert prov.time - ended < FEEDBACK_S <= final.time - ended
        store = engine.store
        history = store.assessment_history(KEY)
        assert [a.id for a in history] == [prov.assessment_id, final.assessment_id]
        assert is_provisional(history[0].report) and not is_provisional(history[1].report)
        assert store.latest_assessment(KEY).id == final.assessment_id  # replaced
        assert {f["source"] for f in history[0].report["feedback"]} == {"template"}
        final = history[1].report["feedback"]  # a positive summary may be the template's
        assert {f["source"] for f in final if f["evidence"]} <= {"llm"}
        assert "llm" in {f["source"] for f in final}
        assert history[1].report["provenance"]["feedback_backend"] == "llm:llm-test"
        # the decision made while the provisional one was shown refers to it
        (did, shown), = events.decided
        (row,) = [d for d in store.decisions(KEY) if d.id == did]
        assert row.assessment_id == shown == prov.assessment_id
        # a decision naming what is on screen keeps that id after the final one came
        later = engine.decide(KEY, "redo", "ana", reason="x", assessment_id=prov.assessment_id)
        assert [d.assessment_id for d in store.decisions(KEY) if d.id == later] == [
            prov.assessment_id]
        # the feedback asked for on the provisional evidence was used: asked once
        feedback_calls = [r for r in server.chat_requests() if r["model"] == "llm-test"]
        assert len(feedback_calls) == 1
        assert store.episode(KEY).state == "assessed"
    finally:
        engine.stop()
        server.__exit__()


def test_feedback_is_asked_again_when_the_final_update_changes_the_evidence(
        tmp_path: Path, task_file: Path) -> None:
    events = Events()
    engine, server, _ = run_take(tmp_path, task_file, True, events)
    try:
        prov, final = events.assessed()
        assert prov.provisional and not final.provisional
        history = engine.store.assessment_history(KEY)
        metrics = [{e["metric"] for e in a.report["evidence"]} for a in history]
        assert metrics[0] != metrics[1]  # the final update brought new evidence
        calls = [r for r in server.chat_requests() if r["model"] == "llm-test"]
        assert len(calls) == 2
        cited = json.loads(calls[1]["messages"][1]["content"])["evidence"]
        assert {e["metric"] for e in cited} == metrics[1]  # asked on the final evidence
        assert final.assessment_id == history[-1].id
    finally:
        engine.stop()
        server.__exit__()


@pytest.mark.parametrize("provisional", [True, False], ids=["provisional", "final"])
def test_a_run_stopped_before_the_final_assessment_assesses_the_take_again(
        tmp_path: Path, provisional: bool) -> None:
    from dqaf_tui.analysis.pipeline import assess
    from dqaf_tui.episode import EpisodeState
    from dqaf_tui.fingerprint import fingerprint
    from dqaf_tui.sources.unitree_json import read_unitree_episode
    from dqaf_tui.store import Store
    from dqaf_tui.task import default_task
    from dqaf_tui.watch.provisional import provisional_note

    root = tmp_path / "rec"
    path = root / KEY
    write_episode(EpisodeSpec(seed=5, images=False, duration=2.0), path)
    report = assess(read_unitree_episode(path), default_task()).model_dump(mode="json")
    if provisional:
        report["provenance"]["notes"].append(provisional_note(True, True))
    with Store.open(tmp_path / "state") as store:  # what a run killed right then left
        store.upsert_episode(KEY, path, fingerprint(path), "unitree_json")
        first = store.add_assessment(KEY, report, fingerprint(path))
        store.set_state(KEY, EpisodeState.ANALYZING)
    events = Events()
    engine = Engine(root, Session(), state_dir=tmp_path / "state", on_event=events,
                    quiet_seconds=1.0)
    engine.start()
    try:
        if provisional:
            events.wait_final(30)
            history = engine.store.assessment_history(KEY)
            assert [a.id for a in history] == [first, history[-1].id]
            assert not is_provisional(history[-1].report)
        else:
            time.sleep(1.5)
            assert engine.idle() and events.assessed() == []
            assert [a.id for a in engine.store.assessment_history(KEY)] == [first]
        assert engine.store.episode(KEY).state == "assessed"
    finally:
        engine.stop()


def test_no_provisional_assessment_while_the_model_server_is_skipped(tmp_path: Path) -> None:
    from concurrent.futures import ThreadPoolExecutor

    from ollama_server import closed_port

    from dqaf_tui.analysis.feedback import TemplateFeedback
    from dqaf_tui.analysis.pipeline import Backends, Context
    from dqaf_tui.llm.client import OllamaClient
    from dqaf_tui.llm.config import OllamaSettings
    from dqaf_tui.llm.fallback import with_fallback
    from dqaf_tui.llm.feedback import LlmFeedback
    from dqaf_tui.llm.guard import Breaker
    from dqaf_tui.sources.unitree_json import read_unitree_episode
    from dqaf_tui.task import default_task
    from dqaf_tui.watch.live import LiveAssessment

    write_episode(EpisodeSpec(seed=5, images=False, duration=2.0), tmp_path / "ep")
    episode = read_unitree_episode(tmp_path / "ep")
    breaker = Breaker(max_failures=1)
    client = OllamaClient(OllamaSettings(host=f"127.0.0.1:{closed_port()}"))
    feedback = with_fallback(LlmFeedback(client, "llm-test"), TemplateFeedback(),
                             breaker=breaker)
    shown: list[object] = []
    with ThreadPoolExecutor(1) as pool:
        def live() -> LiveAssessment:
            return LiveAssessment("ep", default_task(), Backends(feedback=feedback),
                                  Context(), lambda e: None, pool)

        live().finish(episode, provisional=shown.append)
        assert len(shown) == 1  # the model owes the feedback: a provisional one first
        breaker.failed("timeout", at_deadline=True)  # now the server is skipped
        shown.clear()
        report = live().finish(episode, provisional=shown.append)
    assert shown == []  # nothing is pending: the final one at once
    assert {f.source for f in report.feedback} == {"template"}
    client.close()
