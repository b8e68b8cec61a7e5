"""Options and helpers shared by the commands that assess episodes."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.errors import TaskFileError, UsageError
from dqaf_tui.session import ModelOptions, Session
from dqaf_tui.sources.selection import EpisodeSelection, parse_selection

if TYPE_CHECKING:
    from types import FrameType

    from dqaf_tui.batch import Executor, ExecutorKind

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



EXECUTOR_HELP = ("where the per-episode work runs: local (this process, or forked workers; "
                 "the default) or ray (Ray tasks on --ray-address, else on a local Ray; "
                 "needs pip install -e '.[ray]')")


def add_follow_links_option(p: argparse.ArgumentParser) -> None:
    """``--follow-links``: read symbolic links that lead out of the folders given
    (``dqaf_tui.sources.detect``: by default they are reported, not read)."""
    p.add_argument("--follow-links", action="store_true",
                   help="follow symbolic links that lead out of the folders given "
                        "(default: reported, not read)")


def add_executor_option(p: argparse.ArgumentParser) -> None:
    """``--executor {local,ray}`` and ``--ray-address ADDR`` (``dqaf_tui.batch``);
    :func:`executor_of` maps them (and ``--jobs``, where the command has it)."""
    from dqaf_tui.batch import EXECUTORS

    p.add_argument("--executor", choices=EXECUTORS, default="local", help=EXECUTOR_HELP)
    p.add_argument("--ray-address", metavar="ADDR",
                   help="with --executor ray: the cluster's head HOST:PORT, 'auto' "
                        "($RAY_ADDRESS or the cluster started on this machine) or "
                        "ray://HOST:PORT (Ray Client); default: a new local Ray")


def executor_of(args: argparse.Namespace) -> Executor:
    """The executor :func:`add_executor_option`'s options name (local without them);
    ``--ray-address`` without ``--executor ray`` is a usage error, ``--executor ray``
    without Ray installed a one-line error that says how to install it."""
    from dqaf_tui.batch import Executor

    kind: ExecutorKind = "ray" if getattr(args, "executor", None) == "ray" else "local"
    address = getattr(args, "ray_address", None)
    if address is not None and kind != "ray":
        raise UsageError("--ray-address needs --executor ray")
    return Executor(kind=kind, jobs=getattr(args, "jobs", 0) or 0, ray_address=address).check()


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Inside the block, SIGTERM stops the command as Ctrl-C does (``KeyboardInterrupt``:
    workers stopped, files closed, exit status 130); the previous handler after. Only
    the main thread can set handlers: elsewhere the block changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all: into ``.<name>.<pid>.tmp`` in the
    same folder (created with the usual permissions, 0o666 less the umask), then renamed
    over ``path`` (``os.replace``: atomic within a filesystem). A process killed
    meanwhile leaves at most that hidden temporary file, never a torn ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
