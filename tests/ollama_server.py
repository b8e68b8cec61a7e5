"""A loopback HTTP server that speaks the Ollama API, for tests and benchmarks.

It is test infrastructure, not a model: answers are scripted (a callable gets the
parsed chat request and returns the content), so tests built on it prove the client's
code paths (requests as sent, validation, retries, fallbacks, concurrency, latency),
never that a model understood an image.

Implemented (``ollama.md``): ``GET /``, ``/api/version``, ``/api/tags``, ``/api/ps``,
``POST /api/show`` (with ``model_info`` and ``capabilities``), ``POST /api/chat``
streamed (NDJSON, metrics on the last ``done`` line) and not; errors as
``{"error": ...}`` with 400/404/500/503, and mid-stream as an ``{"error": ...}`` line
with HTTP 200. Per-call delay and faults (status, a sleep beyond the client timeout,
replaced content, a mid-stream error, an unparseable body, failing after N calls).
Every request is logged (:attr:`FakeOllama.requests`) with its times, and the largest
number of chat requests in flight at once is kept (:attr:`FakeOllama.max_in_flight`).

Run as a script it serves a demo stand-in for a station's Ollama (models ``vlm-test``
and ``llm-test``) until interrupted: progress that walks through the plan at
``--step-s`` seconds per step, feedback citing the evidence, after ``--vlm-s`` and
``--feedback-s`` seconds:

    python tests/ollama_server.py --port 11435 [--vlm-s 2] [--feedback-s 3] [--step-s 2.5]
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest

VISION, TEXT = ["completion", "vision"], ["completion"]


@dataclass
class Reply:
    """A scripted chat answer (a plain ``str`` from the answer callable is its content)."""

    content: str = ""
    thinking: str | None = None
    done_reason: str = "stop"
    prompt_eval_count: int | None = None
    eval_count: int | None = None


@dataclass
class Fault:
    """What goes wrong with one chat call: ``status`` (HTTP ``status`` with
    ``{"error": message}``), ``sleep`` (``seconds`` before answering), ``content``
    (the answer's content replaced by ``content``), ``midstream`` (an error line after
    the first chunk; HTTP 500 when not streaming), ``garbage`` (a body that is not JSON)."""

    kind: str
    status: int = 500
    message: str = "llama runner process has terminated"
    seconds: float = 0.0
    content: str = ""


FaultPlan = Callable[[int, dict[str, Any]], Fault | None]


def always(fault: Fault) -> FaultPlan:
    return lambda i, req: fault


def first(n: int, fault: Fault) -> FaultPlan:
    """The first ``n`` chat calls fail, the rest succeed."""
    return lambda i, req: fault if i < n else None


def fail_after(n: int, fault: Fault | None = None) -> FaultPlan:
    """The first ``n`` chat calls succeed, every later one fails (a crash mid-episode)."""
    return lambda i, req: (fault or Fault("status", 500)) if i >= n else None


def example_for(schema: dict[str, Any]) -> Any:
    """A value valid for a (simple, ``$defs``-free) JSON schema: the default answer."""
    if "anyOf" in schema:
        return example_for(schema["anyOf"][0])
    if "enum" in schema:
        return schema["enum"][0]
    kind = schema.get("type")
    if kind == "object":
        return {k: example_for(v) for k, v in schema.get("properties", {}).items()}
    if kind == "array":
        n = max(1, schema.get("minItems", 1))
        return [example_for(schema.get("items", {})) for _ in range(n)]
    if kind in ("integer", "number"):
        return schema.get("minimum", 0)
    if kind == "string":
        return "ok"[: schema.get("maxLength", 2)] or ""
    if kind == "boolean":
        return False
    return None


# the scripted model's words (a demo reads them): what it saw, what to change
_WHAT = {"gripper_chatter": "The hand opened and closed repeatedly",
         "ldlj": "The arm moved in jerky corrections",
         "static_fraction": "The arms stood still",
         "action_saturation": "A joint was driven to its limit",
         "idle_lead_in": "The arm waited before starting",
         "idle_lead_out": "The arm rested before the recording stopped"}
_CHANGE = {"gripper_chatter": "Close the hand once, fully, and hold it until the object is "
                              "set down.",
           "ldlj": "Move in one steady motion: speed up gently, slow down as you arrive.",
           "static_fraction": "Keep the motion going; plan the next move while moving.",
           "action_saturation": "Work from a more central posture so no joint hits its stop.",
           "idle_lead_in": "Start moving soon after the recording starts.",
           "idle_lead_out": "Stop the recording once the arm is back at rest."}


def feedback_answer(req: dict[str, Any]) -> str:
    """A valid feedback answer: one item per evidence item that is not an idle end (as
    many as the schema allows) citing it with its window in plain words, or one minor
    item for the whole episode. The window is bounded by the schema's limit (the
    prompt's ``duration_s`` is rounded)."""
    payload = json.loads(req["messages"][1]["content"])
    items_schema = req["format"]["properties"]["items"]
    hi = items_schema["items"]["properties"]["t_end"]["maximum"]
    cited = [e for e in payload["evidence"] if e["status"] != "info"] or payload["evidence"]
    items = [{"what": f"{_WHAT.get(e['metric'], e['metric'])} from {e['t_start']:.1f} s "
                      f"to {e['t_end']:.1f} s ({e['status']})",
              "subtask": e.get("subtask"),
              "t_start": min(e["t_start"], hi), "t_end": min(e["t_end"], hi),
              "change": _CHANGE.get(e["metric"], "Keep the motion smooth and continuous."),
              "evidence": [e["id"]], "severity": e["severity"]}
             for e in cited[:items_schema["maxItems"]]]
    return json.dumps({"items": items or [{
        "what": "no problem seen", "subtask": None, "t_start": 0.0, "t_end": hi,
        "change": "keep going like this", "evidence": [], "severity": "minor"}]})


def estimate_prompt_tokens(req: dict[str, Any]) -> int:
    """A stand-in ``prompt_eval_count``: 4 characters per token, 256 tokens per image."""
    return sum(len(m.get("content") or "") // 4 + 256 * len(m.get("images") or [])
               for m in req.get("messages", []))


@dataclass
class Received:
    """One logged request; ``index`` counts chat calls (-1 for other routes)."""

    method: str
    path: str
    body: Any
    started: float
    ended: float = 0.0
    index: int = -1


@dataclass
class FakeOllama:
    """The server; use as a context manager (or the ``ollama_server`` fixture)."""

    models: dict[str, list[str]] = field(default_factory=lambda: {
        "vlm-test:latest": list(VISION), "llm-test:latest": list(TEXT)})
    answer: Callable[[dict[str, Any]], str | Reply] | None = None
    delay: float | Callable[[dict[str, Any]], float] = 0.0
    fault: FaultPlan | None = None
    version: str = "0.12.6"
    bind: str = "127.0.0.1"  # another address of this machine stands for a remote server
    requests: list[Received] = field(default_factory=list)
    max_in_flight: int = 0
    _in_flight: int = 0
    _chats: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _stop: threading.Event = field(default_factory=threading.Event)
    _httpd: ThreadingHTTPServer | None = None

    def __enter__(self) -> FakeOllama:
        handler = type("Handler", (_Handler,), {"fake": self})
        self._httpd = ThreadingHTTPServer((self.bind, 0), handler)
        self._httpd.daemon_threads = True
        threading.Thread(target=self._httpd.serve_forever, args=(0.02,), daemon=True).start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()

    @property
    def host(self) -> str:
        assert self._httpd is not None
        return f"{self.bind}:{self._httpd.server_address[1]}"

    @property
    def url(self) -> str:
        return f"http://{self.host}"

    def chat_log(self) -> list[Received]:
        with self._lock:
            return [r for r in self.requests if r.path == "/api/chat"]

    def chat_requests(self) -> list[dict[str, Any]]:
        return [r.body for r in self.chat_log()]

    def sleep(self, seconds: float) -> None:
        """Sleep that ends early when the server stops (so teardown never waits)."""
        if seconds > 0:
            self._stop.wait(seconds)

    def _begin(self, rec: Received) -> None:
        with self._lock:
            self.requests.append(rec)
            if rec.path == "/api/chat":
                rec.index = self._chats
                self._chats += 1
                self._in_flight += 1
                self.max_in_flight = max(self.max_in_flight, self._in_flight)

    def _end(self, rec: Received) -> None:
        with self._lock:
            rec.ended = time.monotonic()
            if rec.path == "/api/chat":
                self._in_flight -= 1

    def _find(self, name: str) -> str | None:
        return next((m for m in self.models if m in (name, f"{name}:latest")), None)


class _Handler(BaseHTTPRequestHandler):
    fake: FakeOllama

    def log_message(self, format: str, *args: Any) -> None:  # quiet
        pass

    def _send(self, status: int, body: Any, ctype: str = "application/json") -> None:
        data = body if isinstance(body, bytes) else json.dumps(body).encode()
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def _error(self, status: int, message: str) -> None:
        self._send(status, {"error": message})

    def do_GET(self) -> None:
        self._handle(None)

    def do_POST(self) -> None:
        raw = self.rfile.read(int(self.headers.get("Content-Length") or 0))
        try:
            body = json.loads(raw or b"{}")
        except ValueError:
            body = None
        self._handle(body)

    def _handle(self, body: Any) -> None:
        rec = Received(self.command, self.path, body, time.monotonic())
        fake = self.fake
        fake._begin(rec)
        get = {"/": b"Ollama is running", "/api/version": {"version": fake.version},
               "/api/tags": {"models": [_tag(m) for m in fake.models]},
               "/api/ps": {"models": []}}
        try:
            if self.command == "GET" and self.path in get:
                self._send(200, get[self.path], "text/plain" if self.path == "/"
                           else "application/json")
            elif self.command == "POST" and not isinstance(body, dict):
                self._error(400, "invalid request body")
            elif self.command == "POST" and self.path == "/api/show":
                self._show(body)
            elif self.command == "POST" and self.path == "/api/chat":
                self._chat(body, rec.index)
            else:
                self._send(404, b"404 page not found", "text/plain")
        except OSError:  # the client gave up (timeout): nothing to answer to
            pass
        finally:
            fake._end(rec)

    def _show(self, body: dict[str, Any]) -> None:
        name = self.fake._find(str(body.get("model") or body.get("name") or ""))
        if name is None:
            self._error(404, f"model '{body.get('model')}' not found")
            return
        caps = self.fake.models[name]
        info = {"general.architecture": "qwen25vl" if "vision" in caps else "qwen2",
                "general.parameter_count": 7_000_000_000}
        if "vision" in caps:
            info["qwen25vl.vision.block_count"] = 32
        self._send(200, {"modelfile": f"FROM {name}", "parameters": "temperature 0.1",
                         "template": "{{ .Prompt }}", "details": _DETAILS,
                         "model_info": info, "capabilities": caps})

    def _chat(self, req: dict[str, Any], index: int) -> None:
        fake = self.fake
        name = fake._find(str(req.get("model") or ""))
        if name is None:
            self._error(404, f"model '{req.get('model')}' not found, try pulling it first")
            return
        delay = fake.delay(req) if callable(fake.delay) else fake.delay
        fault = fake.fault(index, req) if fake.fault else None
        kind = fault.kind if fault is not None else ""
        fake.sleep(delay + (fault.seconds if fault is not None and kind == "sleep" else 0.0))
        if fault is not None and kind == "status":
            self._error(fault.status, fault.message)
            return
        stream = req.get("stream", True)
        if kind == "garbage":
            self._send(200, b"<html>upstream proxy error</html>\n", "application/json")
            return
        if kind == "midstream" and not stream:
            self._error(500, fault.message)  # type: ignore[union-attr]
            return
        reply = self._reply(req)
        if kind == "content":
            reply.content = fault.content  # type: ignore[union-attr]
        if stream:
            self._stream(req, reply, fault)
        else:
            self._send(200, _final(req, reply, with_message=True))

    def _reply(self, req: dict[str, Any]) -> Reply:
        fn = self.fake.answer
        if fn is None:
            fmt = req.get("format")
            content = json.dumps(example_for(fmt)) if isinstance(fmt, dict) else "ok"
            return Reply(content=content)
        out = fn(req)
        return out if isinstance(out, Reply) else Reply(content=str(out))

    def _stream(self, req: dict[str, Any], reply: Reply, fault: Fault | None) -> None:
        self.send_response(200)
        self.send_header("Content-Type", "application/x-ndjson")
        self.end_headers()
        for i, chunk in enumerate(_chunks(reply.content)):
            line = {"model": req["model"], "created_at": _now(),
                    "message": {"role": "assistant", "content": chunk}, "done": False}
            self.wfile.write(json.dumps(line).encode() + b"\n")
            self.wfile.flush()
            if i == 0 and fault is not None and fault.kind == "midstream":
                self.wfile.write(json.dumps({"error": fault.message}).encode() + b"\n")
                return
        self.wfile.write(json.dumps(_final(req, reply, with_message=False)).encode() + b"\n")


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _chunks(text: str, n: int = 3) -> Iterator[str]:
    size = max(1, -(-len(text) // n))
    for i in range(0, max(len(text), 1), size):
        yield text[i:i + size]


def _final(req: dict[str, Any], reply: Reply, with_message: bool) -> dict[str, Any]:
    msg: dict[str, Any] = {"role": "assistant", "content": reply.content if with_message
                           else ""}
    if reply.thinking is not None and with_message:
        msg["thinking"] = reply.thinking
    prompt = reply.prompt_eval_count
    return {"model": req["model"], "created_at": _now(), "message": msg, "done": True,
            "done_reason": reply.done_reason, "total_duration": 1_500_000_000,
            "load_duration": 10_000_000,
            "prompt_eval_count": estimate_prompt_tokens(req) if prompt is None else prompt,
            "prompt_eval_duration": 400_000_000,
            "eval_count": reply.eval_count or max(1, len(reply.content) // 4),
            "eval_duration": 1_000_000_000}


_DETAILS = {"parent_model": "", "format": "gguf", "family": "qwen2", "families": ["qwen2"],
            "parameter_size": "7.6B", "quantization_level": "Q4_K_M"}


def _tag(name: str) -> dict[str, Any]:
    return {"name": name, "model": name, "modified_at": "2026-01-01T00:00:00Z",
            "size": 6_000_000_000, "digest": "0" * 64, "details": _DETAILS}


def other_local_address() -> str | None:
    """An address of this machine that is not a loopback one (None when it has none):
    a server bound there is reached without leaving the machine, yet the program must
    treat it as a remote one."""
    import ipaddress

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.123", 9))  # no packet is sent: this only picks a route
            addr = str(s.getsockname()[0])
        except OSError:
            return None
    return None if ipaddress.ip_address(addr).is_loopback else addr


def closed_port() -> int:
    """A local port nobody listens on (a server that is down)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def paced_answer(step_s: float) -> Callable[[dict[str, Any]], str]:
    """Answers for a demo: a semantic call at clip time ``t`` says the plan step
    ``1 + t // step_s`` is ``(t % step_s) / step_s`` done (the last step at most 99 %);
    any other call gets :func:`feedback_answer` (or a schema example)."""
    import re

    now_t = re.compile(r"now \(t = ([0-9.]+) s\)")

    def answer(req: dict[str, Any]) -> str:
        props = (req.get("format") or {}).get("properties", {})
        if "subtask" in props:
            n = len(props["subtask"]["enum"])
            found = now_t.search(str(req["messages"][-1].get("content") or ""))
            t = float(found.group(1)) if found else 0.0
            step = min(n, 1 + int(t // step_s))
            done = 99 if step == n and t >= n * step_s else int(100 * (t % step_s) / step_s)
            return json.dumps({"subtask": step, "completion": done, "anomaly": False,
                               "rationale": f"step {step} at t={t:.1f} s"})
        if "items" in props:
            return feedback_answer(req)
        return json.dumps(example_for(req.get("format") or {}))

    return answer


def main(argv: list[str] | None = None) -> int:
    """Serve the demo stand-in (module docstring) until Ctrl-C."""
    import argparse

    ap = argparse.ArgumentParser(description="a loopback stand-in for Ollama (demo)")
    ap.add_argument("--port", type=int, default=11435)
    ap.add_argument("--vlm-s", type=float, default=2.0)
    ap.add_argument("--feedback-s", type=float, default=3.0)
    ap.add_argument("--step-s", type=float, default=2.5)
    a = ap.parse_args(argv)
    server = FakeOllama(answer=paced_answer(a.step_s), delay=lambda req: (
        a.vlm_s if str(req.get("model", "")).startswith("vlm-test") else a.feedback_s))
    handler = type("Handler", (_Handler,), {"fake": server})
    httpd = ThreadingHTTPServer(("127.0.0.1", a.port), handler)
    httpd.daemon_threads = True
    print(f"stand-in Ollama on 127.0.0.1:{a.port} (models vlm-test, llm-test); Ctrl-C stops",
          flush=True)
    try:
        httpd.serve_forever(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        httpd.server_close()
    return 0


@pytest.fixture
def ollama_server() -> Iterator[FakeOllama]:
    """A running :class:`FakeOllama`, stopped after the test."""
    with FakeOllama() as server:
        yield server


if __name__ == "__main__":
    raise SystemExit(main())
