"""Model server and model settings: host, model tags, timeouts, runner options.

Contract (``ollama.md``):

- the host comes from the setting, else ``OLLAMA_HOST``, else ``127.0.0.1:11434``;
  forms ``host``, ``host:port``, ``:port``, ``http://host:port``, ``https://host``,
  ``[::1]:port`` are accepted and normalized to ``scheme://host:port`` with the same
  default ports as the server itself (11434 without a scheme, 80 / 443 with one);
- runner options (``num_ctx``) stay constant across calls: changing them forces a
  model reload on the server;
- every request has a timeout (the client's default is none: it would wait forever).
"""

from __future__ import annotations

import os
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 11434
DEFAULT_VLM = "qwen2.5vl:7b"


def normalize_host(host: str | None) -> str:
    """``scheme://host:port`` for any accepted host form (see module docstring).

    >>> normalize_host(None)
    'http://127.0.0.1:11434'
    >>> normalize_host("10.0.0.5:9000")
    'http://10.0.0.5:9000'
    >>> normalize_host("http://station")
    'http://station:80'
    """
    raw = (host or "").strip().rstrip("/")
    if not raw:
        return f"http://{DEFAULT_HOST}:{DEFAULT_PORT}"
    if "://" in raw:
        scheme = raw.split("://", 1)[0].lower()
        default_port = 443 if scheme == "https" else 80
    else:
        scheme, default_port = "http", DEFAULT_PORT
        raw = f"http://{raw}"
    parts = urlsplit(raw)
    name = parts.hostname or DEFAULT_HOST
    try:
        port = parts.port or default_port
    except ValueError:
        raise ValueError(f"invalid port in model server address {host!r}") from None
    if ":" in name:  # IPv6 literal
        name = f"[{name}]"
    path = parts.path.rstrip("/")
    return f"{scheme}://{name}:{port}{path}"


class OllamaSettings(BaseModel):
    """Everything the model stages need to talk to the server.

    ``llm_model`` None means: use the VLM for feedback too (one model in memory, no
    swapping on an 8 GB GPU). ``max_in_flight`` bounds requests in flight per client
    (the server queues the rest); ``concurrency`` is how many semantic updates
    ``trace()`` runs at once.
    """

    model_config = ConfigDict(extra="forbid")

    host: str | None = None
    vlm_model: str = DEFAULT_VLM
    llm_model: str | None = None
    timeout_s: float = Field(default=90.0, gt=0)
    connect_timeout_s: float = Field(default=3.0, gt=0)
    health_timeout_s: float = Field(default=5.0, gt=0)
    keep_alive: str = "30m"
    num_ctx: int = Field(default=16384, ge=512)
    ctx_margin: int = Field(default=256, ge=0)
    num_predict: int = Field(default=512, ge=16)
    max_num_predict: int = Field(default=2048, ge=16)
    seed: int = 42
    temperature: float = 0.0
    retries: int = Field(default=2, ge=0)
    backoff_s: float = Field(default=0.5, ge=0)
    answer_attempts: int = Field(default=3, ge=1)
    stream: bool = False
    max_in_flight: int = Field(default=2, ge=1)
    concurrency: int = Field(default=2, ge=1)
    episode_deadline_s: float = Field(default=240.0, gt=0)
    max_failures: int = Field(default=3, ge=1)
    max_side: int = Field(default=448, ge=64)
    jpeg_quality: int = Field(default=85, ge=10, le=100)
    clip_frames: int = Field(default=5, ge=1)
    clip_seconds: float = Field(default=2.5, gt=0)

    @property
    def base_url(self) -> str:
        """The normalized server address (setting, else ``OLLAMA_HOST``, else default)."""
        return normalize_host(self.host if self.host else os.environ.get("OLLAMA_HOST"))

    @property
    def feedback_model(self) -> str:
        """The text model for feedback (the VLM when none is set)."""
        return self.llm_model or self.vlm_model

    def options(self, num_predict: int | None = None) -> dict[str, float | int]:
        """Runner and sampling options sent with every chat: greedy, seeded, fixed context."""
        return {"temperature": self.temperature, "seed": self.seed, "num_ctx": self.num_ctx,
                "num_predict": num_predict or self.num_predict}
