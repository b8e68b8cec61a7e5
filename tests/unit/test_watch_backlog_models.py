"""The backlog with model stages: every take found at start-up is assessed at once with
the embedded backends (provisional), the models' assessments follow one by one while
the station is quiet, and a take recorded meanwhile is never behind them.

Real recorder folders (the simulator's bytes), the headless engine, and the loopback
model server (``ollama_server.py``) answering each VLM call after ``VLM_S`` and each
feedback call after ``FEEDBACK_S``: this proves the engine's scheduling, not a model.
"""

from __future__ import annotations

import contextlib
import json
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from ollama_server import FakeOllama, feedback_answer
from watched_task import TASK, captioned_task

from dqaf_tui.events import Assessed, Event, StateChanged
from dqaf_tui.session import ModelOptions, Session
from dqaf_tui.simulate import EpisodeSpec, write_episode
from dqaf_tui.watch.engine import Engine
from dqaf_tui.watch.provisional import is_provisional

VLM_S, FEEDBACK_S = 0.5, 0.5
BACKLOG = [f"{TASK}/episode_{i:04d}" for i in range(1, 5)]
TAKE = f"{TASK}/episode_0100"
NOW_T = re.compile(r"now \(t = ([0-9.]+) s\)")


def progress_answer(req: dict[str, Any], duration: float) -> str:
    """Progress that follows the clip's time through the plan."""
    n = len(req["format"]["properties"]["subtask"]["enum"])
    t = float(NOW_T.search(req["messages"][-1]["content"]).group(1))  # type: ignore[union-attr]
    pos = min(0.999, t / duration) * n
    return json.dumps({"subtask": 1 + int(pos), "completion": int(100 * (pos % 1)),
                       "rationale": f"step {1 + int(pos)}", "anomaly": False})


class Events:
    def __init__(self) -> None:
        self.items: list[tuple[float, Event]] = []
        self.cond = threading.Condition()

    def __call__(self, e: Event) -> None:
        with self.cond:
            self.items.append((time.monotonic(), e))
            self.cond.notify_all()

    def assessed(self, key: str | None = None) -> list[Assessed]:
        with self.cond:
            return [e for _, e in self.items if isinstance(e, Assessed)
                    and (key is None or e.episode == key)]

    def wait(self, done: Any, timeout: float = 90.0) -> None:
        with self.cond:
            assert self.cond.wait_for(done, timeout), "the engine did not get there in time"

    def finals(self, keys: list[str]) -> bool:
        return all(any(not e.provisional for e in self.assessed(k)) for k in keys)


@pytest.fixture(scope="module")
def task_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return captioned_task(tmp_path_factory.mktemp("task"))


def server(vlm_s: float = VLM_S) -> FakeOllama:
    def answer(req: dict[str, Any]) -> str:
        if req["model"].startswith("vlm-test"):
            return progress_answer(req, 6.0)
        return feedback_answer(req)

    return FakeOllama(answer=answer, delay=lambda req: vlm_s if req["model"].startswith(
        "vlm-test") else FEEDBACK_S)


@contextlib.contextmanager
def watching(tmp_path: Path, task_file: Path, events: Events,
             vlm_s: float = VLM_S) -> Iterator[Engine]:
    """The engine watching ``tmp_path / "rec"`` (state in ``tmp_path / "state"``) with
    the loopback models, stopped afterwards."""
    with server(vlm_s) as srv:
        models = ModelOptions(enabled=True, host=srv.host, vlm_model="vlm-test",
                              llm_model="llm-test")
        engine = Engine(tmp_path / "rec", Session(task_file=task_file, models=models),
                        state_dir=tmp_path / "state", on_event=events, quiet_seconds=2.0)
        engine.start()
        try:
            yield engine
        finally:
            engine.stop()


def record_backlog(root: Path) -> None:
    for i, key in enumerate(BACKLOG):
        write_episode(EpisodeSpec(seed=20 + i, duration=6.0, cameras=("color_0",)), root / key)


def test_the_backlog_is_assessed_at_once_then_by_the_models(tmp_path: Path,
                                                            task_file: Path) -> None:
    record_backlog(tmp_path / "rec")
    events = Events()
    with watching(tmp_path, task_file, events) as engine:
        events.wait(lambda: events.finals(BACKLOG))
        order = events.assessed()
        # every backlog take had its embedded assessment before any model pass ended
        first_final = next(i for i, e in enumerate(order) if not e.provisional)
        assert {e.episode for e in order[:first_final]} == set(BACKLOG)
        assert all(e.provisional for e in order[:first_final])
        store = engine.store
        for key in BACKLOG:
            prov, final = store.assessment_history(key)
            assert is_provisional(prov.report) and not is_provisional(final.report)
            assert prov.report["provenance"]["semantic_backend"].startswith("kinematic")
            assert {f["source"] for f in prov.report["feedback"]} == {"template"}
            assert any("still to come" in n for n in prov.report["provenance"]["notes"])
            assert final.report["provenance"]["feedback_backend"] == "llm:llm-test"
            assert {u["source"] for u in final.report["semantic_trace"]} == {"vlm"}
            assert store.episode(key).state == "assessed"


def test_a_take_recorded_meanwhile_is_not_behind_the_backlogs_model_passes(
        tmp_path: Path, task_file: Path) -> None:
    record_backlog(tmp_path / "rec")
    events = Events()
    with watching(tmp_path, task_file, events):
        events.wait(lambda: len(events.assessed()) >= len(BACKLOG))  # first passes
        write_episode(EpisodeSpec(seed=7, duration=4.0, cameras=("color_0",)),
                      tmp_path / "rec" / TAKE, realtime=True)
        ended = time.monotonic()
        events.wait(lambda: events.finals([TAKE, *BACKLOG]))
        with events.cond:
            items = list(events.items)
    started = next(t for t, e in items if isinstance(e, StateChanged)
                   and e.episode == TAKE and e.state == "recording")
    take_final = next(t for t, e in items if isinstance(e, Assessed)
                      and e.episode == TAKE and not e.provisional)
    take_first = next(t for t, e in items if isinstance(e, Assessed) and e.episode == TAKE)
    during = [e.episode for t, e in items if isinstance(e, Assessed)
              and e.episode in BACKLOG and not e.provisional and started < t < take_final]
    # at most the backlog's model pass already under way when the take began
    assert len(during) <= 1, during
    assert take_first - ended < 1.0  # its provisional one did not wait for the models


def test_a_backlog_left_provisional_gets_its_model_pass_at_the_next_start(
        tmp_path: Path, task_file: Path) -> None:
    record_backlog(tmp_path / "rec")
    events = Events()
    with watching(tmp_path, task_file, events, vlm_s=60.0):  # models never answer here
        events.wait(lambda: len(events.assessed()) >= len(BACKLOG))
        first = events.assessed()
    assert {e.episode for e in first} == set(BACKLOG)
    assert all(e.provisional for e in first)
    again = Events()
    with watching(tmp_path, task_file, again) as engine:
        again.wait(lambda: again.finals(BACKLOG))
        for key in BACKLOG:
            history = engine.store.assessment_history(key)
            assert not is_provisional(history[-1].report)
            assert any(is_provisional(a.report) for a in history[:-1])
