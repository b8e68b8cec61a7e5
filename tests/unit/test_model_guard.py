"""A silent or failing model server costs one deadline, not minutes: deadlines, a breaker.

Against the loopback Ollama server (``ollama_server.py``) made to accept chats and
never answer them (it passes the health check): requests are cut at the episode's
deadline, the semantic and feedback stages share that deadline, and the circuit
breaker opened by the first episode makes the next one skip the models at once, which
the engine says in its backends status. Also the breaker's cool-down and probe on a
fake clock, and the wordings of a server that answers HTTP 200 with garbage.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from ollama_server import FakeOllama, Fault, always
from pydantic import BaseModel
from waiting import Events

from dqaf_tui.analysis.fusion import fuse
from dqaf_tui.analysis.pipeline import Backends
from dqaf_tui.events import Assessed, BackendsChanged
from dqaf_tui.llm.client import LlmError, OllamaClient, deadline_scope
from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.guard import Breaker
from dqaf_tui.llm.health import check_health
from dqaf_tui.report import SemanticUpdate
from dqaf_tui.session import ModelOptions, Session
from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.task import Task
from dqaf_tui.watch.engine import Engine

TASK = "pick can"
DEADLINE_S = 2.0


class _Pong(BaseModel):
    ok: bool


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_breaker_opens_after_failures_in_a_row_and_probes_after_the_cooldown() -> None:
    clock = Clock()
    b = Breaker(max_failures=3, cooldown_s=60.0, max_cooldown_s=200.0, clock=clock,
                wall=clock)
    assert not b.failed("timeout") and not b.failed("unreachable")
    b.succeeded()  # a success restarts the count
    assert not b.failed("timeout") and not b.failed("timeout")
    assert not b.failed("deadline")  # not sent: says nothing about the server
    assert b.blocked() == "" and b.failed("server_error")  # the third in a row opens it
    assert "3 failed model calls in a row, last: server_error" in b.blocked()
    assert "models skipped until" in b.status()
    clock.now += 59.0
    assert b.blocked()
    clock.now += 2.0
    assert b.blocked() == ""          # the probe may go ...
    assert b.blocked() != ""          # ... alone
    assert b.failed("timeout")        # it failed: open again, for twice as long
    clock.now += 119.0
    assert b.blocked()
    clock.now += 2.0
    assert b.blocked() == ""
    b.succeeded()
    assert b.status() == "" and b.blocked() == "" and not b.is_open


def test_a_call_cut_by_the_deadline_opens_the_breaker_at_once() -> None:
    b = Breaker(max_failures=3)
    assert b.failed("timeout", at_deadline=True)
    assert "no answer within the episode deadline" in b.status()


def test_requests_are_cut_at_the_deadline_not_at_the_request_timeout() -> None:
    with FakeOllama(fault=always(Fault("sleep", seconds=60.0))) as server:
        client = OllamaClient(OllamaSettings(host=server.host, timeout_s=90.0, retries=2))
        msgs = [{"role": "user", "content": "hi"}]
        t0 = time.monotonic()
        with deadline_scope(time.monotonic() + 0.6), pytest.raises(LlmError) as err:
            client.chat_structured("vlm-test", msgs, _Pong)
        assert time.monotonic() - t0 < 1.5
        assert err.value.kind == "timeout"
        client.close()


def finals(events: Events) -> dict[str | None, Assessed]:
    return {e.episode: e for e in events.of(Assessed) if not e.provisional}


def test_a_server_that_never_answers_costs_one_deadline_then_is_skipped(
        tmp_path: Path) -> None:
    # the task and its expert live outside the watched folder: only the two takes are
    # assessed, in an order the test reads from their events
    src = simulate(tmp_path / "lib" / TASK, n_good=0, n_bad=0, n_experts=1, seed=3,
                   images=True, cameras=("color_0",), expert_images="reference")
    keys = [f"{TASK}/episode_{i:04d}" for i in (1, 2)]
    for i, key in enumerate(keys):
        write_episode(EpisodeSpec(seed=20 + i, duration=3.0, cameras=("color_0",)),
                      tmp_path / "rec" / key)
    events = Events()
    with FakeOllama(fault=always(Fault("sleep", seconds=120.0))) as server:
        settings = OllamaSettings(episode_deadline_s=DEADLINE_S)
        models = ModelOptions(enabled=True, host=server.host, vlm_model="vlm-test",
                              llm_model="llm-test", settings=settings)
        engine = Engine(tmp_path / "rec", Session(task_file=src.task_file, models=models),
                        state_dir=tmp_path / "state", on_event=events, quiet_seconds=1.0)
        engine.start()
        try:
            end = time.monotonic() + 60
            while time.monotonic() < end and len(finals(events)) < 2:
                time.sleep(0.05)
            done = finals(events)
            assert set(done) == set(keys)
            # the backlog's embedded (provisional) assessments came first, then the model
            # passes one after the other
            provisional = [e for e in events.of(Assessed) if e.provisional]
            assert {e.episode for e in provisional} == set(keys)
            first, second = sorted(keys, key=lambda k: done[k].time)
            spent = {first: done[first].time - max(e.time for e in provisional),
                     second: done[second].time - done[first].time}
            # the first take: the VLM updates hang until the deadline, the feedback is
            # not even tried (the deadline is shared and the breaker is open)
            assert DEADLINE_S - 0.2 <= spent[first] < DEADLINE_S + 1.5
            # the second take skips the models at once
            assert spent[second] < 1.0
            # the only chats: the first take's two VLM updates (2.5 s and its end)
            assert [r.body["model"] for r in server.chat_log()] == ["vlm-test"] * 2
            report = engine.store.latest_assessment(second).report
            assert {u["source"] for u in report["semantic_trace"]} == {"kinematic"}
            assert {f["source"] for f in report["feedback"]} == {"template"}
            status = [e.detail for e in events.of(BackendsChanged)]
            assert status[0].startswith("VLM vlm-test ok")
            assert any("models skipped until" in s and "-> kinematic" in s for s in status)
            assert "models skipped until" in engine.backends_status
        finally:
            engine.stop()


def _upd(t: float, p: float, source: str) -> SemanticUpdate:
    return SemanticUpdate(t=t, progress=p, subtask=1, completion=p, source=source)  # type: ignore[arg-type]


def test_no_agreement_is_claimed_when_every_vlm_update_fell_back() -> None:
    kin = [_upd(2.5, 10, "kinematic"), _upd(5.0, 40, "kinematic")]
    fell_back = [u.model_copy() for u in kin]  # what FallbackSemantic reports
    _, notes = fuse(fell_back, kin)
    assert not any("agree" in n for n in notes)
    _, notes = fuse([_upd(2.5, 12, "vlm"), _upd(5.0, 40, "kinematic")], kin)
    assert notes == ["VLM and kinematic progress agree within 30 points (compared at 1 "
                     "updates)"]


def test_http_200_with_garbage_is_not_called_unreachable_nor_doubled() -> None:
    from dqaf_tui.llm.fallback import FallbackLog, with_fallback
    from dqaf_tui.llm.feedback import LlmFeedback

    with FakeOllama(fault=always(Fault("garbage"))) as server:
        settings = OllamaSettings(host=server.host, retries=0)
        health = check_health(settings)
        assert health.reachable  # version, tags and show answer; only chats are garbage
        client = OllamaClient(settings)
        log = FallbackLog()
        fb = with_fallback(LlmFeedback(client, "llm-test"), _Template(), log=log)
        fb.write(_assessment(), Task(name="pick", plan=["reach"]))
        (note,) = log.notes("ep")
        assert "bad_response: bad_response:" not in note and "bad_response: " in note
        client.close()


def test_an_http_server_that_is_not_ollama_is_named_so() -> None:
    from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

    class Garbage(BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            body = b"<html>upstream proxy error</html>"
            self.send_response(200)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Garbage)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        health = check_health(OllamaSettings(host=f"127.0.0.1:{httpd.server_address[1]}"))
    finally:
        httpd.shutdown()
        httpd.server_close()
    why = health.why_not("vlm-test", vision=True)
    assert not health.reachable and health.answered
    assert "answers, but not as an Ollama server" in why and "not reachable" not in why
    assert "HTTP 200, the body is not JSON" in why


class _Template:
    name = "template"

    def write(self, a: object, task: object) -> list:
        return []


def _assessment():  # the smallest valid assessment of a 3 s episode
    from dqaf_tui.report import Assessment, EpisodeInfo, Provenance, Quality, ThresholdInfo

    return Assessment(
        episode=EpisodeInfo(id="ep", path="/x/ep", format="unitree_json", duration_s=3.0,
                            frames=90, fps=30.0, status="complete", robot="g1_dex3"),
        quality=Quality(score=10.0, telemetry_score=10.0), metrics={},
        thresholds=ThresholdInfo(source="uncalibrated"), verdict="pass",
        provenance=Provenance(version="0"))


def test_the_semantic_and_feedback_stages_share_one_deadline(tmp_path: Path) -> None:
    from dqaf_tui.analysis.pipeline import assess
    from dqaf_tui.llm.health import HealthReport, ModelHealth
    from dqaf_tui.llm.selection import select_model_backends
    from dqaf_tui.sources.unitree_json import read_unitree_episode

    folder = tmp_path / "episode_0001"
    write_episode(EpisodeSpec(seed=4, duration=3.0, cameras=("color_0",)), folder)
    episode = read_unitree_episode(folder)
    task = Task(name="pick", plan=["reach", "grasp", "lift"])
    # the VLM answers in 0.8 s, the feedback would take 6 s: well within the request
    # timeout (90 s), but the episode has 2 s for both
    with FakeOllama(delay=lambda req: 0.8 if req["model"] == "vlm-test" else 6.0) as server:
        settings = OllamaSettings(host=server.host, vlm_model="vlm-test", llm_model="llm-test",
                                  episode_deadline_s=DEADLINE_S)
        health = HealthReport(host=settings.base_url, reachable=True, models={
            "vlm-test": ModelHealth("vlm-test", True, "vlm-test:latest", True),
            "llm-test": ModelHealth("llm-test", True, "llm-test:latest", False)})
        backends = select_model_backends(Backends(), task, ModelOptions(), settings, health)
        t0 = time.monotonic()
        report = assess(episode, task, backends)
        spent = time.monotonic() - t0
    assert DEADLINE_S - 0.2 <= spent < DEADLINE_S + 0.8
    assert {u.source for u in report.semantic_trace} == {"vlm"}  # in time
    assert {f.source for f in report.feedback} == {"template"}   # cut at the deadline
    assert any(n.startswith("feedback: the model writer failed (timeout") and "deadline" in n
               for n in report.provenance.notes)
