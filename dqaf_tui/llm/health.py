"""Health check of the model server: reachable? version? models present? vision?

Contract: ``check_health`` never raises and never waits longer than the settings'
``health_timeout_s`` per request. It asks ``GET /api/version``, ``GET /api/tags`` and,
for each configured model that is present, ``POST /api/show`` (its ``capabilities``
say whether it takes images; older servers without ``capabilities`` are judged from
``model_info`` keys, else "unknown"). The result says in words what is missing.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import httpx

from dqaf_tui.llm.client import LlmError, OllamaClient, shared_ssl_context
from dqaf_tui.llm.config import OllamaSettings


@dataclass
class ModelHealth:
    """One configured model: present on the server, capabilities, vision (None: unknown)."""

    name: str
    present: bool = False
    tag: str = ""
    vision: bool | None = None
    capabilities: list[str] = field(default_factory=list)
    detail: str = ""


@dataclass
class HealthReport:
    """What the server can do for the configured models."""

    host: str
    reachable: bool = False
    answered: bool = False  # something answered over HTTP, usable or not
    version: str | None = None
    error: str = ""
    models: dict[str, ModelHealth] = field(default_factory=dict)
    elapsed_ms: float = 0.0

    def vlm_usable(self, model: str) -> bool:
        """Reachable, present and able to take images."""
        m = self.models.get(model)
        return self.reachable and m is not None and m.present and m.vision is True

    def llm_usable(self, model: str) -> bool:
        """Reachable and present."""
        m = self.models.get(model)
        return self.reachable and m is not None and m.present

    def why_not(self, model: str, vision: bool = False) -> str:
        """In words, why ``model`` cannot be used ('' when it can)."""
        if not self.reachable and self.answered:
            return f"model server {self.host} answers, but not as an Ollama server ({self.error})"
        if not self.reachable:
            return f"model server {self.host} not reachable ({self.error})"
        m = self.models.get(model)
        if m is None or not m.present:
            return f"model {model!r} is not on the server (copy it to the station, see " \
                   "local_models.md)"
        if vision and m.vision is not True:
            return f"model {model!r} " + ("does not take images" if m.vision is False
                                          else "does not report a vision capability")
        return ""


def find_tag(wanted: str, tags: Sequence[str]) -> str | None:
    """The server tag of ``wanted`` (``name`` means ``name:latest``), or None."""
    for tag in tags:
        if tag == wanted or (":" not in wanted and tag == f"{wanted}:latest"):
            return tag
    return None


def _vision(show: object) -> bool | None:
    caps = getattr(show, "capabilities", None)
    if caps is not None:
        return "vision" in caps
    info = getattr(show, "modelinfo", None) or {}
    if any(".vision." in k for k in info):
        return True
    return None


def check_health(settings: OllamaSettings, models: Sequence[str] | None = None
                 ) -> HealthReport:
    """Probe the server for ``models`` (default: the VLM and the feedback model)."""
    t0 = time.perf_counter()
    wanted = list(dict.fromkeys(models or [settings.vlm_model, settings.feedback_model]))
    report = HealthReport(host=settings.base_url)
    timeout = httpx.Timeout(settings.health_timeout_s, connect=settings.connect_timeout_s)
    status = 0
    try:
        r = httpx.get(f"{report.host}/api/version", timeout=timeout,
                      verify=shared_ssl_context())
        report.answered, status = True, r.status_code
        r.raise_for_status()
        report.version = str(_json_object(r).get("version", ""))
        report.reachable = True
    except httpx.HTTPStatusError as e:
        report.error = f"/api/version: HTTP {e.response.status_code}"
    except ValueError as e:  # an HTTP answer whose body is not what Ollama sends
        report.error = f"/api/version: HTTP {status}, {e}" if status else str(e)
    except httpx.HTTPError as e:
        report.answered = False
        report.error = f"{type(e).__name__}: {e}" if str(e) else type(e).__name__
    if report.reachable:
        client = OllamaClient(settings, timeout_s=settings.health_timeout_s)
        try:
            _models(client, wanted, report)
        finally:
            client.close()
    report.elapsed_ms = round((time.perf_counter() - t0) * 1000.0, 3)
    return report


def _json_object(r: httpx.Response) -> dict[str, object]:
    """The response body as a JSON object; ValueError in words when it is not one."""
    try:
        body = r.json()
    except ValueError:
        raise ValueError("the body is not JSON") from None
    if not isinstance(body, dict):
        raise ValueError("the body is not a JSON object")
    return body


def _models(client: OllamaClient, wanted: list[str], report: HealthReport) -> None:
    try:
        tags = client.list_models()
    except LlmError as e:
        report.reachable = False
        report.answered = report.answered or e.kind == "bad_response"
        report.error = (f"/api/tags: {e.args[0]}" if e.kind == "bad_response"
                        else f"/api/tags failed ({e})")
        return
    for name in wanted:
        m = ModelHealth(name=name)
        report.models[name] = m
        tag = find_tag(name, tags)
        if tag is None:
            m.detail = "not on the server"
            continue
        m.present, m.tag = True, tag
        try:
            show = client.show(tag)
        except LlmError as e:
            m.detail = f"/api/show failed ({e})"
            continue
        m.capabilities = list(show.capabilities or [])
        m.vision = _vision(show)
