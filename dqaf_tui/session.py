"""What an assessing command needs besides the episode: its task and its backends.

Task resolution for an episode (``interfaces.md``): the ``--task`` file when given;
else the ``task.toml`` found next to the episode (its folder or up to three parents);
else built-in defaults, and the report says which (``provenance.task_source``).

Backends are chosen once per task: the kinematic progress backend when the task has a
reference demonstration that can be read; a VLM backend when models are enabled and
the server answers its health check (``llm``); the template feedback writer unless an
LLM is available. Reference episodes are read once and cached; a task with a single
reference leaves a note in ``notes`` (commands print them as warnings).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.analysis.pipeline import Backends, Context
from dqaf_tui.episode import Episode
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.task import Task, default_task, find_task_file, load_task

if TYPE_CHECKING:
    from dqaf_tui.llm.config import OllamaSettings

logger = logging.getLogger(__name__)


@dataclass
class ModelOptions:
    """Model settings from the command line; ``host`` None: ``llm.config`` reads
    ``$OLLAMA_HOST`` (the one place it is read), else the default server. ``settings``:
    the other model settings (timeouts, deadline, breaker), default
    ``llm.config.OllamaSettings()``.

    A ``host`` that cannot be a server address (``127.0.0.1:180912``, ``http://[::1``)
    is a :class:`~dqaf_tui.errors.UsageError` at once, and so is a bad
    ``$OLLAMA_HOST`` when models are enabled."""

    enabled: bool = False
    host: str | None = None
    vlm_model: str | None = None
    llm_model: str | None = None
    settings: OllamaSettings | None = None

    def __post_init__(self) -> None:
        if self.host or self.enabled:
            from dqaf_tui.llm.config import HostError, server_address

            try:
                server_address(self.host)
            except HostError as e:
                raise UsageError(f"--ollama-host: {e}" if self.host else str(e)) from None

    @property
    def server(self) -> str:
        """The normalized address of the model server these options name."""
        from dqaf_tui.llm.config import server_address

        return server_address(self.host)


@dataclass
class Session:
    """Resolves tasks and backends for the episodes of one command run."""

    task_file: Path | None = None
    models: ModelOptions = field(default_factory=ModelOptions)
    operator: str | None = None
    _tasks: dict[Path | None, tuple[Task, str]] = field(default_factory=dict)
    _backends: dict[int, Backends] = field(default_factory=dict)
    _embedded: dict[int, Backends] = field(default_factory=dict)
    _references: dict[Path, Episode] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def task_for(self, episode_path: Path) -> tuple[Task, str]:
        """The task of an episode and where it came from (``file:<path>`` or ``defaults``)."""
        path = self.task_file if self.task_file is not None else find_task_file(episode_path)
        key = path.resolve() if path is not None else None
        if key not in self._tasks:
            if path is None:
                self._tasks[key] = (default_task(), "defaults")
            else:
                self._tasks[key] = (load_task(path), f"file:{path}")
        return self._tasks[key]

    def context(self, source: str) -> Context:
        return Context(operator=self.operator, task_source=source)

    def references(self, task: Task) -> list[Episode]:
        """The task's reference episodes, read once; unreadable ones are noted."""
        from dqaf_tui.sources.detect import discover_one

        out: list[Episode] = []
        if task.reference is None:
            return out
        for p in task.reference.all_episodes:
            if p not in self._references:
                try:
                    self._references[p] = discover_one(p, robot_hint=task.robot).load()
                except DqafError as e:
                    logger.warning("reference %s cannot be read: %s", p, e)
                    self._note(f"reference {p} cannot be read ({e}): no kinematic progress")
                    continue
            out.append(self._references[p])
        return out

    def backends_for(self, task: Task) -> Backends:
        """Backends for a task, chosen once (see module docstring)."""
        key = id(task)
        if key in self._backends:
            return self._backends[key]
        backends = self.embedded_backends_for(task)
        if self.models.enabled:
            from dqaf_tui.llm.selection import select_model_backends

            backends = select_model_backends(backends, task, self.models,
                                             self.models.settings)
        self._backends[key] = backends
        return backends

    def embedded_backends_for(self, task: Task) -> Backends:
        """The backends for a task without any model (the kinematic progress, the
        template feedback), whether models are enabled or not; chosen once."""
        key = id(task)
        if key in self._embedded:
            return self._embedded[key]
        from dqaf_tui.analysis.progress import KinematicProgress

        refs = self.references(task)
        notes: list[str] = []
        kinematic = KinematicProgress(refs, task) if refs else None
        if task.reference is None:
            notes.append("the task names no reference demonstration: no semantic trace")
        elif len(refs) == 1:
            self._note(f"task {task.name!r} has only one reference demonstration: progress "
                       f"is steadier with 3-5 ('dqaf-tui calibrate' picks them)")
        backends = Backends(semantic=kinematic, kinematic=None, notes=notes)
        self._embedded[key] = backends
        return backends

    def _note(self, msg: str) -> None:
        if msg not in self.notes:
            self.notes.append(msg)


def describe_backends(backends: Backends, models_enabled: bool,
                      server: str | None = None) -> str:
    """The backends in words for a status bar: ``VLM qwen2.5vl:7b ok``,
    ``VLM offline -> kinematic``, ``kinematic (models off)``; then, when the model
    server's breaker is open, ``· models skipped until 14:32:05 (...) -> kinematic``,
    and when ``server`` (the model server's address, models enabled) is not on this
    machine, ``· REMOTE model server http://10.0.0.5:11434: frames leave the station``."""
    sem = backends.semantic.name if backends.semantic is not None else "none"
    fb = backends.feedback.name
    llm = f" · LLM {fb.split('llm:', 1)[1].split()[0]}" if "llm:" in fb else ""
    base = "kinematic" if sem != "none" else "telemetry only"
    if "vlm:" in sem:
        base = "kinematic" if backends.kinematic is not None else "telemetry only"
        text = f"VLM {sem.split('vlm:', 1)[1].split()[0]} ok{llm}"
    elif models_enabled:
        text = f"VLM offline -> {base}{llm}"
    else:
        text = f"{base} (models off)"
    if models_enabled:
        from dqaf_tui.llm.config import is_local
        from dqaf_tui.llm.selection import model_status

        skipped = model_status(backends.semantic, backends.feedback)
        if skipped:
            text += f" · {skipped} -> {base}, template feedback"
        if server and not is_local(server):
            text += f" · REMOTE model server {server}: frames leave the station"
    return text
