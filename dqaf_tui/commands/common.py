"""Options and helpers shared by the commands that assess episodes."""

from __future__ import annotations

import argparse
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from dqaf_tui.episode import Episode
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.session import ModelOptions, Session


def add_model_options(p: argparse.ArgumentParser) -> None:
    """``--no-vlm`` and the model options (``interfaces.md``)."""
    p.add_argument("--no-vlm", action="store_true",
                   help="contact no model server: kinematic progress and template feedback")
    p.add_argument("--vlm-model", metavar="NAME", help="Ollama vision model tag")
    p.add_argument("--llm-model", metavar="NAME", help="Ollama text model tag for feedback")
    p.add_argument("--ollama-host", metavar="HOST",
                   help="model server (default: $OLLAMA_HOST or 127.0.0.1:11434)")


def add_assessing_options(p: argparse.ArgumentParser) -> None:
    """``--task``, ``--operator``, ``--no-vlm`` and the model options (``interfaces.md``)."""
    p.add_argument("--task", type=Path, metavar="TASK.toml",
                   help="task file (default: task.toml next to the episodes, else defaults)")
    add_model_options(p)
    p.add_argument("--operator", metavar="NAME", help="operator name recorded with results")


def model_options(args: argparse.Namespace) -> ModelOptions:
    """The model settings given by :func:`add_model_options`' options."""
    return ModelOptions(
        enabled=not getattr(args, "no_vlm", True),
        host=getattr(args, "ollama_host", None) or os.environ.get("OLLAMA_HOST"),
        vlm_model=getattr(args, "vlm_model", None),
        llm_model=getattr(args, "llm_model", None))


def checked_task_file(task_file: Path | str | None) -> Path | None:
    """The ``--task`` file, which must exist (a usage error otherwise)."""
    if task_file is not None and not Path(task_file).is_file():
        raise UsageError(f"--task {task_file}: no such task file")
    return Path(task_file) if task_file is not None else None


def session_from_args(args: argparse.Namespace) -> Session:
    return Session(task_file=checked_task_file(getattr(args, "task", None)),
                   models=model_options(args), operator=getattr(args, "operator", None))


@dataclass
class FailedHandle:
    """A path that yields no episode: loading it raises the discovery error."""

    id: str
    path: Path
    error: DqafError
    format: str = "unknown"

    def load(self) -> Episode:
        raise self.error


def discover_all(paths: Sequence[Path], session: Session) -> Iterator:
    """Episode handles of every path in order; a path without episodes yields a
    handle whose ``load`` raises the error that lists what was looked for."""
    from dqaf_tui.sources.detect import discover

    for path in paths:
        try:
            task, _ = session.task_for(path)
            topics = task.mcap
            yield from discover(path, robot_hint=task.robot, mcap_topics=topics)
        except DqafError as e:
            yield FailedHandle(id=path.name or str(path), path=path, error=e)
