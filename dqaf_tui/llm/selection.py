"""Backend selection at start-up: model stages when the server can serve them.

``select_model_backends(backends, task, models)`` takes the embedded stages (kinematic
progress as ``backends.semantic``, the template writer as ``backends.feedback``) and,
after one health check per server and model set (cached for ``HEALTH_TTL_S``), returns:

- ``semantic``: the VLM wrapped with the kinematic backend as per-update fallback
  (``with_fallback``), when the VLM is present and takes images and the task has a
  plan; ``kinematic`` then keeps the embedded backend for the cross-check
  (``analysis.fusion``);
- ``feedback``: the LLM writer wrapped with the template writer as fallback, when the
  feedback model is present;
- ``notes``: why a model stage was not used.

Both wrappers share one :class:`~dqaf_tui.llm.fallback.FallbackLog` and one episode
deadline (``guard.Deadlines``); per episode, ``log.notes(episode_id)`` and the wrappers'
``name_for(episode_id)`` give the provenance of what actually ran. Every stage on one
server shares that server's circuit breaker (``guard.Breaker``, kept for the process:
it carries over between episodes and tasks); :func:`model_status` words it. A server
that is not on this machine adds a note saying that frames leave the station.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from typing import TYPE_CHECKING, Any, Protocol

from dqaf_tui.llm.config import DEFAULT_VLM, OllamaSettings, remote_warning
from dqaf_tui.llm.guard import Breaker, Deadlines
from dqaf_tui.llm.health import HealthReport, check_health
from dqaf_tui.task import Task

if TYPE_CHECKING:
    from dqaf_tui.analysis.pipeline import Backends
    from dqaf_tui.llm.client import OllamaClient

logger = logging.getLogger(__name__)


class ModelChoice(Protocol):
    """The model options of the command line (``session.ModelOptions``, a layer above):
    the server and the model names, None for the default."""

    @property
    def host(self) -> str | None: ...

    @property
    def vlm_model(self) -> str | None: ...

    @property
    def llm_model(self) -> str | None: ...


HEALTH_TTL_S = 60.0
_health_cache: dict[tuple[str, tuple[str, ...]], tuple[float, HealthReport]] = {}
_cache_lock = threading.Lock()
_clients: dict[str, OllamaClient] = {}
_breakers: dict[str, Breaker] = {}


def settings_for(models: ModelChoice, base: OllamaSettings | None = None) -> OllamaSettings:
    """Settings from command-line model options (``host``, ``vlm_model``, ``llm_model``)
    over ``base`` (the config file's settings, else defaults)."""
    base = base or OllamaSettings()
    update: dict[str, Any] = {}
    if getattr(models, "host", None):
        update["host"] = models.host
    update["vlm_model"] = getattr(models, "vlm_model", None) or base.vlm_model or DEFAULT_VLM
    if getattr(models, "llm_model", None):
        update["llm_model"] = models.llm_model
    return base.model_copy(update=update)


def cached_health(settings: OllamaSettings) -> HealthReport:
    """``check_health`` for these settings, reused for ``HEALTH_TTL_S`` seconds."""
    key = (settings.base_url, (settings.vlm_model, settings.feedback_model))
    now = time.monotonic()
    with _cache_lock:
        hit = _health_cache.get(key)
        if hit is not None and now - hit[0] < HEALTH_TTL_S:
            return hit[1]
    report = check_health(settings)
    with _cache_lock:
        _health_cache[key] = (now, report)
    return report


def _client(settings: OllamaSettings) -> OllamaClient:
    """One client per distinct settings (shared so ``max_in_flight`` bounds the station)."""
    from dqaf_tui.llm.client import OllamaClient

    key = settings.model_dump_json()
    with _cache_lock:
        if key not in _clients:
            _clients[key] = OllamaClient(settings)
        return _clients[key]


def breaker_for(settings: OllamaSettings) -> Breaker:
    """The circuit breaker of the settings' server, one per server for the process."""
    with _cache_lock:
        if settings.base_url not in _breakers:
            _breakers[settings.base_url] = Breaker(settings.max_failures, settings.cooldown_s,
                                                   settings.max_cooldown_s)
        return _breakers[settings.base_url]


def model_status(*stages: object) -> str:
    """The breaker of the first model stage among ``stages`` in words ('' when none is
    open or no stage uses a model)."""
    for stage in stages:
        breaker = getattr(stage, "breaker", None)
        if isinstance(breaker, Breaker):
            return breaker.status()
    return ""


def select_model_backends(backends: Backends, task: Task, models: ModelChoice,
                          settings: OllamaSettings | None = None,
                          health: HealthReport | None = None) -> Backends:
    """The stages to use for ``task`` (see the module docstring); ``backends`` is a
    ``pipeline.Backends`` holding the embedded stages, returned updated (a copy)."""
    from dqaf_tui.llm.fallback import FallbackLog, with_fallback
    from dqaf_tui.llm.feedback import LlmFeedback
    from dqaf_tui.llm.semantic import VlmProgress

    s = settings_for(models, settings)
    report = health or cached_health(s)
    notes = list(backends.notes)
    log = FallbackLog()
    guard: dict[str, Any] = {"log": log, "breaker": breaker_for(s),
                             "deadlines": Deadlines(s.episode_deadline_s),
                             "deadline_s": s.episode_deadline_s, "max_failures": s.max_failures}
    semantic, kinematic, feedback = backends.semantic, backends.kinematic, backends.feedback
    why = report.why_not(s.vlm_model, vision=True)
    if why:
        notes.append(f"VLM not used: {why}; " + ("kinematic progress used" if semantic
                                                else "no semantic trace"))
    elif not task.plan:
        notes.append("VLM not used: the task has no plan to judge progress against")
    else:
        vlm = VlmProgress(_client(s), s.vlm_model)
        kinematic = semantic
        semantic = with_fallback(vlm, semantic, concurrency=s.concurrency, **guard)
    why = report.why_not(s.feedback_model)
    if why:
        notes.append(f"LLM feedback not used: {why}; template feedback used")
    else:
        feedback = with_fallback(LlmFeedback(_client(s), s.feedback_model), feedback, **guard)
    remote = remote_warning(s.base_url)
    if remote and (semantic is not backends.semantic or feedback is not backends.feedback):
        notes.append(remote)
    logger.info("task %s on %s: semantic %s, feedback %s%s", task.name, s.base_url,
                getattr(semantic, "name", "none"), getattr(feedback, "name", "none"),
                "".join(f"; {n}" for n in notes[len(backends.notes):]))
    return dataclasses.replace(backends, semantic=semantic, kinematic=kinematic,
                               feedback=feedback, notes=notes)
