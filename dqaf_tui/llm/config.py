"""Model server and model settings: host, model tags, timeouts, runner options.

Contract (``ollama.md``):

- the host comes from the setting, else ``OLLAMA_HOST``, else ``127.0.0.1:11434``;
  forms ``host``, ``host:port``, ``:port``, ``http://host:port``, ``https://host``,
  ``[::1]:port`` are accepted and normalized to ``scheme://host:port`` with the same
  default ports as the server itself (11434 without a scheme, 80 / 443 with one);
- an address that cannot be one (a port out of 1..65535, a broken IPv6 literal, a
  scheme other than http/https) raises :class:`HostError` saying so, in one line;
- :func:`is_local` says whether the server runs on this machine (a loopback or
  unspecified address, or ``localhost``): when it does not, camera frames and reports
  leave the station, and the program says so (status bar, ``doctor``, provenance);
- runner options (``num_ctx``) stay constant across calls: changing them forces a
  model reload on the server;
- every request has a timeout (the client's default is none: it would wait forever).
"""

from __future__ import annotations

import ipaddress
import os
from urllib.parse import urlsplit

from pydantic import BaseModel, ConfigDict, Field

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 11434
DEFAULT_VLM = "qwen2.5vl:7b"


class HostError(ValueError):
    """A model server address that cannot be used (the message says why)."""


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
        if scheme not in ("http", "https"):
            raise HostError(f"model server address {host!r}: the scheme must be http or "
                            "https")
        default_port = 443 if scheme == "https" else 80
    else:
        scheme, default_port = "http", DEFAULT_PORT
        raw = f"http://{raw}"
    try:
        parts = urlsplit(raw)
        name = parts.hostname or DEFAULT_HOST
        port = parts.port if parts.port is not None else default_port
        if not 0 < port < 65536:
            raise ValueError("port out of range")
    except ValueError as e:
        text = str(e)
        why = ("the port must be a number in 1..65535" if "port" in text.lower() else
               "not a valid IPv6 address in brackets, e.g. [::1]:11434" if "IPv6" in text
               else text)
        raise HostError(f"model server address {host!r}: {why}") from None
    if any(c.isspace() for c in name) or "@" in raw.split("://", 1)[1].split("/", 1)[0]:
        raise HostError(f"model server address {host!r}: not a host name")
    if ":" in name:  # IPv6 literal
        name = f"[{name}]"
    path = parts.path.rstrip("/")
    return f"{scheme}://{name}:{port}{path}"


def server_address(host: str | None) -> str:
    """The normalized address of ``host``, else of ``$OLLAMA_HOST``, else the default;
    :class:`HostError` names where a bad one came from."""
    if host:
        return normalize_host(host)
    env = os.environ.get("OLLAMA_HOST")
    try:
        return normalize_host(env)
    except HostError as e:
        raise HostError(f"$OLLAMA_HOST: {e}") from None


def is_local(url: str) -> bool:
    """True when the server at ``url`` (normalized) runs on this machine: a loopback
    address (127.0.0.0/8, ::1), the unspecified address (0.0.0.0, ::, which connect to
    this machine) or the name ``localhost``. Other names are not resolved (that could
    wait for a name server): they count as another machine."""
    name = (urlsplit(url).hostname or "").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        ip = ipaddress.ip_address(name)
    except ValueError:
        return False
    return ip.is_loopback or ip.is_unspecified


def remote_warning(url: str) -> str:
    """The warning for a model server on another machine ('' for a local one)."""
    if is_local(url):
        return ""
    return (f"the model server {url} is not on this machine: camera frames and "
            "assessments are sent to it over the network")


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
    cooldown_s: float = Field(default=120.0, gt=0)
    max_cooldown_s: float = Field(default=900.0, gt=0)
    max_side: int = Field(default=448, ge=64)
    jpeg_quality: int = Field(default=85, ge=10, le=100)
    clip_frames: int = Field(default=5, ge=1)
    clip_seconds: float = Field(default=2.5, gt=0)

    @property
    def base_url(self) -> str:
        """The normalized server address (setting, else ``OLLAMA_HOST``, else default)."""
        return server_address(self.host)

    @property
    def feedback_model(self) -> str:
        """The text model for feedback (the VLM when none is set)."""
        return self.llm_model or self.vlm_model

    def options(self, num_predict: int | None = None) -> dict[str, float | int]:
        """Runner and sampling options sent with every chat: greedy, seeded, fixed context."""
        return {"temperature": self.temperature, "seed": self.seed, "num_ctx": self.num_ctx,
                "num_predict": num_predict or self.num_predict}
