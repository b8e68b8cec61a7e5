"""The Ollama client wrapper: timeouts, retries, structured answers, per-call timings.

Contract:

- one explicit ``ollama.Client(host=..., timeout=httpx.Timeout(...))`` per wrapper
  (never the module-level client, whose timeout is none);
- :meth:`OllamaClient.chat_structured` sends ``format`` = the pydantic model's JSON
  schema with ``temperature``/``seed``/``num_ctx``/``num_predict`` options, ``think=False``
  and ``keep_alive``; reads ``content or thinking``; validates with the pydantic model;
  an invalid answer is retried with the validation error fed back (at most
  ``answer_attempts`` answers); ``done_reason == "length"`` raises ``num_predict`` once;
- HTTP 5xx, a mid-stream error, transport errors and unparseable response bodies are
  retried with exponential backoff (``retries`` times); 400/404 never are;
- every failure leaves as :class:`LlmError` with a ``kind`` (``unreachable``,
  ``timeout``, ``model_missing``, ``bad_request``, ``server_error``, ``bad_response``,
  ``invalid_answer``, ``deadline``), so callers fall back and say why;
- a deadline set with :func:`deadline_scope` bounds the call: no retry once passed,
  and each request's connect, read and write timeouts (and the wait for a request
  slot) are cut to the time left (:class:`DeadlineTransport`), so a server that
  accepts a request and never answers costs at most the deadline, not the deadline
  plus a request timeout;
- at most ``max_in_flight`` requests are in flight per wrapper (a semaphore);
- every call leaves a :class:`CallRecord` (wall ms, server durations, token counts) and
  a warning when ``prompt_eval_count`` comes within ``ctx_margin`` of ``num_ctx`` (the
  server then may have dropped the oldest messages: anchor and reference frames).
  With the server's prompt cache the count may be lower than the prompt: a lower bound.
"""

from __future__ import annotations

import contextlib
import json
import ssl
import threading
import time
from collections.abc import Iterator, Sequence
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any, TypeVar

import httpx
import ollama
from pydantic import BaseModel, ValidationError

from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.schemas import schema_of

M = TypeVar("M", bound=BaseModel)
_DEADLINE: ContextVar[float | None] = ContextVar("dqaf_llm_deadline", default=None)


_SSL: list[ssl.SSLContext] = []


def shared_ssl_context() -> ssl.SSLContext:
    """One default TLS context for every client (building one costs ~0.1 s)."""
    if not _SSL:
        _SSL.append(httpx.create_ssl_context())
    return _SSL[0]


def time_left() -> float | None:
    """Seconds to the deadline of the current :func:`deadline_scope` (None: none set)."""
    deadline = _DEADLINE.get()
    return None if deadline is None else deadline - time.monotonic()


class DeadlineTransport(httpx.BaseTransport):
    """An httpx transport that cuts every request's timeouts to the time left before
    the deadline of the calling thread's :func:`deadline_scope` (a read timeout is
    raised once it passes: the request counts as timed out)."""

    def __init__(self, inner: httpx.BaseTransport) -> None:
        self.inner = inner

    def handle_request(self, request: httpx.Request) -> httpx.Response:
        left = time_left()
        if left is not None:
            if left <= 0:
                raise httpx.ReadTimeout("episode deadline passed", request=request)
            timeout = dict(request.extensions.get("timeout") or {})
            for phase in ("connect", "read", "write", "pool"):
                current = timeout.get(phase)
                timeout[phase] = left if current is None else min(float(current), left)
            request.extensions["timeout"] = timeout
        return self.inner.handle_request(request)

    def close(self) -> None:
        self.inner.close()


class LlmError(Exception):
    """A model call that produced no usable answer; ``kind`` says why (module docstring)."""

    def __init__(self, kind: str, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.kind = kind
        self.status = status

    def __str__(self) -> str:
        return f"{self.kind}: {self.args[0]}"


@contextlib.contextmanager
def deadline_scope(deadline: float | None) -> Iterator[None]:
    """Within the block, calls stop retrying after ``deadline`` (``time.monotonic()``)."""
    token = _DEADLINE.set(deadline)
    try:
        yield
    finally:
        _DEADLINE.reset(token)


@dataclass
class CallRecord:
    """Timings and counts of one structured call (all its HTTP requests together)."""

    label: str
    model: str
    episode: str = ""
    wall_ms: float = 0.0
    server_total_ms: float = 0.0
    load_ms: float = 0.0
    prompt_eval_count: int | None = None
    eval_count: int | None = None
    done_reason: str | None = None
    requests: int = 0
    answers: int = 0
    ok: bool = False
    error: str = ""
    warnings: list[str] = field(default_factory=list)


def classify(exc: BaseException) -> tuple[str, bool, int | None]:
    """``(kind, retryable, http_status)`` of an exception raised by the ollama client."""
    if isinstance(exc, ollama.ResponseError):
        code = exc.status_code
        if code == 404:
            return "model_missing", False, code
        if code == 429 or code >= 500 or code < 0:  # < 0: error line inside a stream
            return "server_error", True, code
        return "bad_request", False, code
    if isinstance(exc, httpx.ConnectTimeout | httpx.ConnectError | ConnectionError):
        return "unreachable", True, None
    if isinstance(exc, httpx.TimeoutException):
        return "timeout", True, None
    if isinstance(exc, httpx.TransportError):
        return "transport", True, None
    return "bad_response", True, None


def _words(kind: str, exc: BaseException) -> str:
    """The failure's message; an unparseable body says what it is."""
    if kind == "bad_response":
        return f"the answer is not an Ollama response ({exc})"
    return str(exc)


def answer_text(content: str | None, thinking: str | None) -> str:
    """The answer of a chat: ``content``, else ``thinking`` (thinking models put it
    there when ``format`` is set), without a Markdown code fence around it."""
    text = (content or "").strip() or (thinking or "").strip()
    if text.startswith("```"):
        text = text.strip("`")
        text = text[4:] if text.lower().startswith("json") else text
    return text.strip()


def validation_summary(err: ValidationError, limit: int = 6) -> str:
    """A short, model-readable list of what was wrong with an answer."""
    parts = []
    for e in err.errors()[:limit]:
        loc = ".".join(str(x) for x in e["loc"]) or "answer"
        parts.append(f"{loc}: {e['msg']}")
    return "; ".join(parts)


class OllamaClient:
    """One explicit ollama client with the station's settings (see module docstring)."""

    def __init__(self, settings: OllamaSettings | None = None, *,
                 timeout_s: float | None = None) -> None:
        self.settings = settings or OllamaSettings()
        self.host = self.settings.base_url
        timeout = httpx.Timeout(timeout_s or self.settings.timeout_s,
                                connect=self.settings.connect_timeout_s)
        transport = DeadlineTransport(httpx.HTTPTransport(verify=shared_ssl_context()))
        self.raw = ollama.Client(host=self.host, timeout=timeout, transport=transport)
        self._slots = threading.Semaphore(self.settings.max_in_flight)
        self._lock = threading.Lock()
        self.records: list[CallRecord] = []
        self.warnings: list[str] = []

    def close(self) -> None:
        self.raw.close()

    # -- plain requests (health) -------------------------------------------------------

    def list_models(self) -> list[str]:
        """Tags of the models on the server (``/api/tags``); raises :class:`LlmError`."""
        resp = self._call(self.raw.list)
        return [m.model or m.name or "" for m in resp.models]

    def show(self, model: str) -> ollama.ShowResponse:
        """``/api/show`` of one model; raises :class:`LlmError` (``model_missing`` on 404)."""
        return self._call(lambda: self.raw.show(model))

    def _call(self, fn: Any) -> Any:
        try:
            return fn()
        except (ConnectionError, httpx.TransportError, ollama.ResponseError, ValueError) as e:
            kind, _, status = classify(e)
            raise LlmError(kind, _words(kind, e), status) from e

    # -- structured chat ---------------------------------------------------------------

    def chat_structured(self, model: str, messages: Sequence[dict[str, Any]],
                        response_model: type[M], *, label: str = "chat",
                        episode: str = "") -> tuple[M, CallRecord]:
        """A validated answer of type ``response_model`` and the call's record.

        Raises :class:`LlmError` when no valid answer came within the bounds."""
        rec = CallRecord(label=label, model=model, episode=episode)
        t0 = time.perf_counter()
        try:
            answer = self._answer(model, list(messages), response_model, rec)
            rec.ok = True
            return answer, rec
        except LlmError as e:
            rec.error = str(e)
            raise
        finally:
            rec.wall_ms = round((time.perf_counter() - t0) * 1000.0, 3)
            with self._lock:
                self.records.append(rec)

    def _answer(self, model: str, messages: list[dict[str, Any]], response_model: type[M],
                rec: CallRecord) -> M:
        schema = schema_of(response_model)
        num_predict = self.settings.num_predict
        raised = False
        problem = ""
        while rec.answers < self.settings.answer_attempts:
            resp = self._request(model, messages, schema, num_predict, rec)
            if resp.done_reason == "length" and not raised:
                raised = True
                num_predict = min(self.settings.max_num_predict, 2 * num_predict)
                self._warn(rec, f"{model}: answer cut at num_predict; raised to {num_predict}")
                continue
            rec.answers += 1
            text = answer_text(resp.message.content, resp.message.thinking)
            try:
                return response_model.model_validate_json(text)
            except ValidationError as e:
                problem = validation_summary(e)
            messages = [*messages, {"role": "assistant", "content": text[:2000] or "(empty)"},
                        {"role": "user", "content": (
                            f"That answer is not valid: {problem}. Reply again with one JSON "
                            "object that matches the schema, and nothing else.")}]
        raise LlmError("invalid_answer", f"{rec.answers} answers, none valid (last: {problem})")

    def _request(self, model: str, messages: list[dict[str, Any]], schema: dict[str, Any],
                 num_predict: int, rec: CallRecord) -> ollama.ChatResponse:
        """One chat, retried on 5xx/transport errors with backoff, within the deadline."""
        deadline = _DEADLINE.get()
        attempt = 0
        while True:
            if deadline is not None and time.monotonic() >= deadline:
                raise LlmError("deadline", "episode deadline passed before the request")
            rec.requests += 1
            try:
                with self._slot(deadline):
                    resp = self._chat_once(model, messages, schema, num_predict)
            except (ConnectionError, httpx.TransportError, ollama.ResponseError,
                    ValueError) as e:
                kind, retryable, status = classify(e)
                if not retryable or attempt >= self.settings.retries:
                    raise LlmError(kind, _words(kind, e), status) from e
                pause = self.settings.backoff_s * (2 ** attempt)
                if deadline is not None and time.monotonic() + pause >= deadline:
                    raise LlmError(kind, f"{e} (no retry: episode deadline)", status) from e
                attempt += 1
                time.sleep(pause)
                continue
            self._note_metrics(resp, rec)
            return resp

    @contextlib.contextmanager
    def _slot(self, deadline: float | None) -> Iterator[None]:
        """One of the ``max_in_flight`` request slots, waited for until the deadline."""
        wait = None if deadline is None else max(0.0, deadline - time.monotonic())
        if not self._slots.acquire(timeout=wait):
            raise httpx.PoolTimeout("no free request slot before the episode deadline")
        try:
            yield
        finally:
            self._slots.release()

    def _chat_once(self, model: str, messages: list[dict[str, Any]], schema: dict[str, Any],
                   num_predict: int) -> ollama.ChatResponse:
        s = self.settings
        kwargs: dict[str, Any] = {"format": schema, "options": s.options(num_predict),
                                  "keep_alive": s.keep_alive, "think": False}
        if not s.stream:
            return self.raw.chat(model=model, messages=messages, stream=False, **kwargs)
        content: list[str] = []
        thinking: list[str] = []
        last: ollama.ChatResponse | None = None
        for part in self.raw.chat(model=model, messages=messages, stream=True, **kwargs):
            content.append(part.message.content or "")
            thinking.append(part.message.thinking or "")
            last = part
        if last is None:
            raise ValueError("empty stream")
        last.message.content = "".join(content)
        last.message.thinking = "".join(thinking) or None
        return last

    def _note_metrics(self, resp: ollama.ChatResponse, rec: CallRecord) -> None:
        rec.server_total_ms += (resp.total_duration or 0) / 1e6
        rec.load_ms += (resp.load_duration or 0) / 1e6
        rec.prompt_eval_count = resp.prompt_eval_count
        rec.eval_count = resp.eval_count
        rec.done_reason = resp.done_reason
        limit = self.settings.num_ctx - self.settings.ctx_margin
        if resp.prompt_eval_count is not None and resp.prompt_eval_count >= limit:
            self._warn(rec, f"{rec.model}: prompt used {resp.prompt_eval_count} tokens of "
                            f"num_ctx {self.settings.num_ctx}: the server may have dropped "
                            "the oldest messages (anchor and reference frames)")

    def _warn(self, rec: CallRecord, message: str) -> None:
        rec.warnings.append(message)
        with self._lock:
            if message not in self.warnings:
                self.warnings.append(message)

    # -- summaries ---------------------------------------------------------------------

    def records_for(self, episode: str) -> list[CallRecord]:
        with self._lock:
            return [r for r in self.records if r.episode == episode]


def timings_ms(records: Sequence[CallRecord], prefix: str) -> dict[str, float]:
    """Provenance timings of a stage: calls, failed calls, wall and server totals (ms)."""
    if not records:
        return {}
    wall = [r.wall_ms for r in records]
    return {f"{prefix}_calls": float(len(records)),
            f"{prefix}_failed": float(sum(not r.ok for r in records)),
            f"{prefix}_wall_total": round(sum(wall), 3),
            f"{prefix}_wall_max": round(max(wall), 3),
            f"{prefix}_server_total": round(sum(r.server_total_ms for r in records), 3)}


def dumps_compact(obj: Any) -> str:
    """JSON for prompts: compact, stable key order, non-ASCII kept."""
    return json.dumps(obj, ensure_ascii=False, separators=(",", ":"), sort_keys=True)
