"""Options and helpers shared by the commands that assess episodes."""

from __future__ import annotations

import argparse
from pathlib import Path

from dqaf_tui.errors import TaskFileError, UsageError
from dqaf_tui.session import ModelOptions, Session
from dqaf_tui.sources.selection import EpisodeSelection, parse_selection

EPISODES_HELP = ("episodes of a LeRobot dataset by episode_index: N, A-B (inclusive), A- "
                 "(to the last), comma-separated, e.g. 0-5,9; an index the dataset lacks "
                 "is an error; LeRobot datasets only")


def _selection(text: str) -> EpisodeSelection:
    try:
        return parse_selection(text)
    except UsageError as e:  # argparse's error: usage line and exit status 2
        raise argparse.ArgumentTypeError(str(e)) from None


def add_episodes_option(p: argparse.ArgumentParser) -> None:
    """``--episodes SPEC`` (``dqaf_tui.sources.selection``); ``args.episodes`` is an
    :class:`EpisodeSelection` or None."""
    p.add_argument("--episodes", type=_selection, metavar="SPEC", help=EPISODES_HELP)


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
        host=getattr(args, "ollama_host", None),  # None: llm.config reads $OLLAMA_HOST
        vlm_model=getattr(args, "vlm_model", None),
        llm_model=getattr(args, "llm_model", None))


def checked_task_file(task_file: Path | str | None, *, valid: bool = False) -> Path | None:
    """The ``--task`` file, which must exist (a usage error otherwise).

    With ``valid``, it must also load (:func:`dqaf_tui.task.load_task`: valid TOML, no
    unknown key, ...), else it is a usage error with the task file's message. For a
    command that runs until stopped (``watch``): it refuses a malformed task before it
    starts, instead of failing every episode with the same error."""
    if task_file is None:
        return None
    if not Path(task_file).is_file():
        raise UsageError(f"--task {task_file}: no such task file")
    if valid:
        from dqaf_tui.task import load_task

        try:
            load_task(task_file)
        except TaskFileError as e:
            raise UsageError(f"--task {task_file}: {e.reason}") from None
    return Path(task_file)


def session_from_args(args: argparse.Namespace, *, valid_task: bool = False) -> Session:
    """The Session of an assessing command; ``valid_task``: see :func:`checked_task_file`."""
    return Session(task_file=checked_task_file(getattr(args, "task", None), valid=valid_task),
                   models=model_options(args), operator=getattr(args, "operator", None))

