"""The commands that read a folder's store (``report``, ``validate``, ``export``): their
shared options, and the catch-up before they read it.

:func:`collect_records` maps the options to ``dqaf_tui.analytics.collect`` (which
assesses whatever is missing or outdated into the store: :func:`plan`, the command's
executor, :func:`store_results`), shows its progress and warnings on stderr, and
returns the records of the episodes found. The executor is ``--executor`` (and
``--ray-address``) where the command has :func:`~dqaf_tui.commands.common.
add_executor_option`'s options, else the local one; SIGTERM stops the refresh as
Ctrl-C does.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.analytics.collect import Collected, plan, store_results
from dqaf_tui.commands.common import (
    add_episodes_option,
    add_follow_links_option,
    add_model_options,
    checked_task_file,
    executor_of,
    model_options,
    sigterm_as_interrupt,
)
from dqaf_tui.commands.progress import ProgressReporter
from dqaf_tui.errors import UsageError
from dqaf_tui.session import Session
from dqaf_tui.store import Store, default_state_dir

if TYPE_CHECKING:
    from dqaf_tui.analytics.records import EpisodeRecord


def add_store_options(p: argparse.ArgumentParser, task_help: str | None = None,
                      task_metavar: str = "TASK.toml") -> None:
    """``--state-dir``, ``--reassess``, ``--task``, ``--episodes``, ``--no-vlm`` and the
    model options."""
    p.add_argument("--state-dir", type=Path, metavar="S",
                   help="state folder holding the store (default: DIR/.dqaf)")
    p.add_argument("--reassess", action="store_true",
                   help="assess every episode again, even when its assessment is current")
    p.add_argument("--task", metavar=task_metavar, help=task_help or (
        "task file for episodes still to assess (default: task.toml next to the episodes)"))
    add_episodes_option(p)
    add_model_options(p)
    add_follow_links_option(p)


def session_for(args: argparse.Namespace, task_file: Path | None) -> Session:
    """The Session of an analytics command (no operator: these commands record none)."""
    return Session(task_file=checked_task_file(task_file), models=model_options(args))


def task_file_of(args: argparse.Namespace) -> Path | None:
    """The ``--task`` file given, if any."""
    task = getattr(args, "task", None)
    return Path(task) if task else None


def state_dir_of(root: Path, state_dir: Path | None) -> Path:
    return Path(state_dir) if state_dir is not None else default_state_dir(root)


def collect_records(args: argparse.Namespace, task_file: Path | None = None,
                    ) -> tuple[Collected, list[EpisodeRecord]]:
    """For a command: assess what is missing under ``args.dir`` into its store (with
    ``task_file`` if given; progress and warnings on stderr) and return the records of
    the episodes found there."""
    from dqaf_tui.analytics.records import load_records

    root = Path(args.dir)
    if not root.exists():
        raise UsageError(f"{root}: no such folder")
    if not root.is_dir() and args.state_dir is None:
        raise UsageError(f"{root}: not a folder (name a state folder with --state-dir)")
    executor = executor_of(args)
    session = session_for(args, task_file)
    with sigterm_as_interrupt(), Store.open(state_dir_of(args.dir, args.state_dir)) as store:
        refresh = plan(args.dir, session, store, reassess=args.reassess,
                       episodes=getattr(args, "episodes", None),
                       follow_links=getattr(args, "follow_links", False))
        # before the progress line: forked workers start without it
        results = executor.assess(session, refresh.handles) if refresh.pending else iter(())
        with ProgressReporter(enabled=sys.stderr.isatty()) as progress:
            collected = store_results(refresh, results, session, store, progress.advance)
            _warn(progress, collected)
        records = load_records(store, collected.keys)
    return collected, records


def _warn(progress: ProgressReporter, collected: Collected) -> None:
    """The failures and the episodes left out, as warnings."""
    for key, message in collected.failures:
        progress.warn(f"{key}: {message}")
    for key in collected.in_progress:
        progress.warn(f"{key}: still being recorded or analysed: left out")
