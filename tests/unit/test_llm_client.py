"""The Ollama client wrapper against a loopback server that speaks the Ollama API.

These tests prove the client's code paths: the requests as sent (options, format,
keep_alive, think), retries and their limits, error kinds, validation with the error
fed back, ``done_reason == "length"``, the context warning, timings and the bound on
requests in flight. The server's answers are scripted: nothing here shows that any
model understands anything.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator

import httpx
import ollama
import pytest
from ollama_server import FakeOllama, Fault, Reply, always, closed_port, first

from dqaf_tui.llm.client import LlmError, OllamaClient, deadline_scope
from dqaf_tui.llm.config import OllamaSettings, normalize_host
from dqaf_tui.llm.schemas import schema_of, semantic_answer_model

ANSWER = semantic_answer_model(3)
MSGS = [{"role": "user", "content": "progress?"}]
GOOD = '{"subtask": 2, "completion": 40, "rationale": "grasping", "anomaly": false}'


@pytest.fixture
def server() -> Iterator[FakeOllama]:
    with FakeOllama() as s:
        yield s


def client_for(server: FakeOllama, **kw: object) -> OllamaClient:
    opts: dict[str, object] = {"host": server.host, "backoff_s": 0.01, "timeout_s": 5.0}
    opts.update(kw)
    return OllamaClient(OllamaSettings(**opts))  # type: ignore[arg-type]


@pytest.mark.parametrize(("raw", "url"), [
    (None, "http://127.0.0.1:11434"), ("", "http://127.0.0.1:11434"),
    ("station", "http://station:11434"), ("10.0.0.5:9000", "http://10.0.0.5:9000"),
    (":9000", "http://127.0.0.1:9000"), ("http://10.0.0.5:9000/", "http://10.0.0.5:9000"),
    ("http://station", "http://station:80"), ("https://station", "https://station:443"),
    ("[::1]:9000", "http://[::1]:9000"),
])
def test_host_forms_are_normalized(raw: str | None, url: str) -> None:
    assert normalize_host(raw) == url


def test_host_comes_from_setting_then_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OLLAMA_HOST", "10.1.1.1:1234")
    assert OllamaSettings().base_url == "http://10.1.1.1:1234"
    assert OllamaSettings(host="10.2.2.2").base_url == "http://10.2.2.2:11434"
    monkeypatch.delenv("OLLAMA_HOST")
    assert OllamaSettings().base_url == "http://127.0.0.1:11434"


def test_explicit_client_with_timeouts(server: FakeOllama) -> None:
    c = client_for(server, timeout_s=7.0, connect_timeout_s=1.5)
    assert isinstance(c.raw, ollama.Client)
    assert c.raw is not getattr(ollama, "_client", None)
    timeout = c.raw._client.timeout
    assert (timeout.read, timeout.connect) == (7.0, 1.5)


@pytest.mark.parametrize("stream", [False, True])
def test_request_carries_schema_options_keep_alive(server: FakeOllama, stream: bool) -> None:
    server.answer = lambda req: GOOD
    answer, rec = client_for(server, stream=stream).chat_structured(
        "vlm-test", MSGS, ANSWER, episode="ep1")
    assert (answer.subtask, answer.completion) == (2, 40)  # type: ignore[attr-defined]
    [req] = server.chat_requests()
    assert req["format"] == schema_of(ANSWER)
    assert req["format"]["properties"]["subtask"]["enum"] == [1, 2, 3]
    assert req["options"] == {"temperature": 0.0, "seed": 42, "num_ctx": 16384,
                              "num_predict": 512}
    assert req["keep_alive"] == "30m"
    assert req["think"] is False
    assert req["stream"] is stream
    assert rec.ok and rec.episode == "ep1" and rec.requests == 1
    assert rec.server_total_ms == pytest.approx(1500.0) and rec.eval_count


def test_5xx_is_retried_then_succeeds(server: FakeOllama) -> None:
    server.fault = first(2, Fault("status", 500))
    server.answer = lambda req: GOOD
    _, rec = client_for(server, retries=2).chat_structured("vlm-test", MSGS, ANSWER)
    assert rec.requests == 3 and len(server.chat_requests()) == 3


def test_retries_are_bounded(server: FakeOllama) -> None:
    server.fault = always(Fault("status", 503, "server busy"))
    with pytest.raises(LlmError) as err:
        client_for(server, retries=2).chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "server_error" and err.value.status == 503
    assert len(server.chat_requests()) == 3


@pytest.mark.parametrize(("status", "kind"), [(400, "bad_request"), (404, "model_missing")])
def test_400_and_404_are_not_retried(server: FakeOllama, status: int, kind: str) -> None:
    server.fault = always(Fault("status", status, "this model only supports one image"))
    with pytest.raises(LlmError) as err:
        client_for(server, retries=3).chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == kind
    assert len(server.chat_requests()) == 1


def test_unknown_model_is_model_missing(server: FakeOllama) -> None:
    with pytest.raises(LlmError) as err:
        client_for(server).chat_structured("nope:1b", MSGS, ANSWER)
    assert err.value.kind == "model_missing"


@pytest.mark.parametrize("stream", [False, True])
def test_server_down_is_unreachable(stream: bool) -> None:
    c = OllamaClient(OllamaSettings(host=f"127.0.0.1:{closed_port()}", retries=1,
                                    backoff_s=0.01, stream=stream))
    t0 = time.monotonic()
    with pytest.raises(LlmError) as err:
        c.chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "unreachable"
    assert time.monotonic() - t0 < 2.0


def test_timeout_gives_up_within_the_client_timeout(server: FakeOllama) -> None:
    server.fault = always(Fault("sleep", seconds=3.0))
    t0 = time.monotonic()
    with pytest.raises(LlmError) as err:
        client_for(server, timeout_s=0.3, retries=0).chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "timeout"
    assert time.monotonic() - t0 < 1.5


def test_midstream_error_is_retried(server: FakeOllama) -> None:
    server.fault = first(1, Fault("midstream", message="runner crashed"))
    server.answer = lambda req: GOOD
    answer, rec = client_for(server, stream=True).chat_structured("vlm-test", MSGS, ANSWER)
    assert answer.subtask == 2 and rec.requests == 2  # type: ignore[attr-defined]
    server.fault = always(Fault("midstream", message="runner crashed"))
    with pytest.raises(LlmError) as err:
        client_for(server, stream=True, retries=1).chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "server_error" and "runner crashed" in str(err.value)


@pytest.mark.parametrize("stream", [False, True])
def test_unparseable_body_is_bad_response(server: FakeOllama, stream: bool) -> None:
    server.fault = always(Fault("garbage"))
    with pytest.raises(LlmError) as err:
        client_for(server, stream=stream, retries=1).chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "bad_response"
    assert len(server.chat_requests()) == 2


def test_invalid_answer_is_retried_with_the_error_fed_back(server: FakeOllama) -> None:
    answers = iter(["not json at all", '{"subtask": 9, "completion": 10, "rationale": "x", '
                                       '"anomaly": false}', GOOD])
    server.answer = lambda req: next(answers)
    answer, rec = client_for(server).chat_structured("vlm-test", MSGS, ANSWER)
    assert answer.subtask == 2 and rec.answers == 3  # type: ignore[attr-defined]
    reqs = server.chat_requests()
    second, third = reqs[1]["messages"], reqs[2]["messages"]
    assert second[-2] == {"role": "assistant", "content": "not json at all"}
    assert "not valid" in second[-1]["content"] and "Invalid JSON" in second[-1]["content"]
    assert "subtask" in third[-1]["content"] and "1, 2 or 3" in third[-1]["content"]


def test_schema_violations_exhaust_the_attempts(server: FakeOllama) -> None:
    server.fault = always(Fault("content", content='{"subtask": 0, "completion": 500}'))
    with pytest.raises(LlmError) as err:
        client_for(server, answer_attempts=2).chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "invalid_answer"
    assert len(server.chat_requests()) == 2


def test_length_raises_num_predict_once(server: FakeOllama) -> None:
    answers = iter([Reply('{"subtask": 2, "compl', done_reason="length"), Reply(GOOD)])
    server.answer = lambda req: next(answers)
    _, rec = client_for(server).chat_structured("vlm-test", MSGS, ANSWER)
    preds = [r["options"]["num_predict"] for r in server.chat_requests()]
    assert preds == [512, 1024]
    assert any("num_predict" in w for w in rec.warnings)
    server.answer = lambda req: Reply('{"subtask": 2', done_reason="length")
    with pytest.raises(LlmError):
        client_for(server, answer_attempts=2).chat_structured("vlm-test", MSGS, ANSWER)
    assert [r["options"]["num_predict"] for r in server.chat_requests()[2:]] == [512, 1024, 1024]


def test_answer_in_thinking_is_read(server: FakeOllama) -> None:
    server.answer = lambda req: Reply(content="", thinking=GOOD)
    answer, _ = client_for(server).chat_structured("vlm-test", MSGS, ANSWER)
    assert answer.rationale == "grasping"  # type: ignore[attr-defined]


def test_context_warning_near_num_ctx(server: FakeOllama) -> None:
    c = client_for(server, num_ctx=4096, ctx_margin=256)
    server.answer = lambda req: Reply(GOOD, prompt_eval_count=3000)
    _, rec = c.chat_structured("vlm-test", MSGS, ANSWER)
    assert rec.warnings == [] and c.warnings == []
    server.answer = lambda req: Reply(GOOD, prompt_eval_count=3900)
    _, rec = c.chat_structured("vlm-test", MSGS, ANSWER)
    assert rec.prompt_eval_count == 3900
    assert len(rec.warnings) == 1 and "dropped" in rec.warnings[0] and c.warnings


def test_timings_are_recorded(server: FakeOllama) -> None:
    server.delay = 0.15
    c = client_for(server)
    c.chat_structured("vlm-test", MSGS, ANSWER, episode="e7", label="semantic t=2.5")
    [rec] = c.records_for("e7")
    assert rec.wall_ms >= 150.0 and rec.label == "semantic t=2.5"


@pytest.mark.parametrize("limit", [2, 4])
def test_requests_in_flight_are_bounded(server: FakeOllama, limit: int) -> None:
    server.delay = 0.15
    c = client_for(server, max_in_flight=limit)
    threads = [threading.Thread(target=c.chat_structured, args=("vlm-test", MSGS, ANSWER))
               for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert len(server.chat_requests()) == 8
    assert server.max_in_flight == limit


def test_deadline_stops_retries(server: FakeOllama) -> None:
    server.fault = always(Fault("status", 500))
    c = client_for(server, retries=10, backoff_s=0.2)
    t0 = time.monotonic()
    with deadline_scope(time.monotonic() + 0.3), pytest.raises(LlmError):
        c.chat_structured("vlm-test", MSGS, ANSWER)
    assert time.monotonic() - t0 < 1.0
    assert len(server.chat_requests()) <= 3
    with deadline_scope(time.monotonic() - 1.0), pytest.raises(LlmError) as err:
        c.chat_structured("vlm-test", MSGS, ANSWER)
    assert err.value.kind == "deadline"


def test_health_routes_through_plain_requests(server: FakeOllama) -> None:
    c = client_for(server)
    assert "vlm-test:latest" in c.list_models()
    assert "vision" in (c.show("vlm-test").capabilities or [])
    with pytest.raises(LlmError) as err:
        c.show("missing")
    assert err.value.kind == "model_missing"
    assert json.loads(httpx.get(f"{server.url}/api/version").text)["version"]
