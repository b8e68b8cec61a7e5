"""Make sure every episode under a folder has a current assessment in the store.

``report``, ``validate`` and ``export`` use the assessments already in the store of the
folder's state directory (``DIR/.dqaf`` or ``--state-dir``) and assess whatever is
missing or outdated, the way ``analyze`` assesses (same Session, same ``assess``) and
storing it the way the watcher does (``upsert_episode(..., state="analyzing")`` then
``add_assessment``).

- **Episodes**: everything :func:`dqaf_tui.sources.detect.discover` finds under DIR;
  with ``--episodes`` only those episodes of the LeRobot dataset(s) there
  (``dqaf_tui.sources.selection``: a usage error when DIR holds other episodes or
  lacks an index), so the command's results cover those episodes only.
- **Key**: the key the store already has for that path (so a sub-folder of a watched
  tree reuses the watcher's keys), else the path relative to DIR (``key_of``, as the
  watcher names it); an episode of a LeRobot dataset is ``<dataset>/<episode id>``.
- **Outdated**: the content fingerprint or the report layout changed
  (``Store.needs_analysis``), or the thresholds the task resolves to now differ from
  those stored in the report (e.g. the task was calibrated since), or ``--reassess``.
- **In progress**: an episode the store marks ``recording``/``analyzing`` whose files
  changed in the last :data:`QUIET_SECONDS` is left to the watcher and not counted.
- An episode that cannot be read is marked ``failed`` with its reason and left out.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dqaf_tui.commands.common import (
    add_episodes_option,
    add_model_options,
    checked_task_file,
    model_options,
)
from dqaf_tui.episode import SourceFormat
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.session import Session
from dqaf_tui.store import Store, default_state_dir
from dqaf_tui.task import Task
from dqaf_tui.watch.discovery import key_of
from dqaf_tui.watch.tracker import last_change_wall

if TYPE_CHECKING:
    from dqaf_tui.analytics.records import EpisodeRecord
    from dqaf_tui.sources.selection import EpisodeSelection

QUIET_SECONDS = 30.0
_BUSY_STATES = ("recording", "analyzing")
_THRESHOLD_FIELDS = ("source", "values", "spreads", "segment_values", "segment_spreads")

Progress = Callable[[str], None]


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


def session_for(args: argparse.Namespace, task_file: Path | None) -> Session:
    """The Session of an analytics command (no operator: these commands record none)."""
    return Session(task_file=checked_task_file(task_file), models=model_options(args))


def task_file_of(args: argparse.Namespace) -> Path | None:
    """The ``--task`` file given, if any."""
    task = getattr(args, "task", None)
    return Path(task) if task else None


def state_dir_of(root: Path, state_dir: Path | None) -> Path:
    return Path(state_dir) if state_dir is not None else default_state_dir(root)


@dataclass
class Collected:
    """What :func:`collect` found and did. ``keys``: the episodes under DIR that have a
    current assessment, in discovery order."""

    keys: list[str] = field(default_factory=list)
    assessed: list[str] = field(default_factory=list)
    failures: list[tuple[str, str]] = field(default_factory=list)
    in_progress: list[str] = field(default_factory=list)


def _thresholds_changed(report: dict[str, Any], task: Task) -> bool:
    from dqaf_tui.analysis.pipeline import _threshold_info
    from dqaf_tui.analysis.thresholds import resolve

    now = _threshold_info(resolve(task)).model_dump(mode="json")
    stored = report.get("thresholds")
    if not isinstance(stored, dict):
        return True
    return any(stored.get(name) != now.get(name) for name in _THRESHOLD_FIELDS)


class _Keys:
    """Store keys of discovered episodes (see the module docstring)."""

    def __init__(self, root: Path, store: Store) -> None:
        self.root = root
        self.by_path: dict[str, list[str]] = {}
        for row in store.episodes():
            self.by_path.setdefault(row.path, []).append(row.key)

    def __call__(self, path: Path, fmt: SourceFormat, ident: str) -> str:
        known = self.by_path.get(str(path.absolute()), [])
        if fmt is SourceFormat.LEROBOT:
            known = [k for k in known if k == ident or k.endswith("/" + ident)]
        if len(known) == 1:
            return known[0]
        rel = key_of(self.root, path)
        if fmt is SourceFormat.LEROBOT:
            return ident if rel == "." else f"{rel}/{ident}"
        return rel


def collect(root: Path, session: Session, store: Store, *, reassess: bool = False,
            progress: Progress | None = None,
            episodes: EpisodeSelection | None = None) -> Collected:
    """Assess into ``store`` every episode under ``root`` (of ``episodes`` if given)
    without a current assessment (see the module docstring). Raises DqafError when
    ``root`` holds no episode, UsageError when ``episodes`` cannot be selected there."""
    from dqaf_tui.commands.common import FailedHandle, discover_all

    root = Path(root).resolve()
    if not root.exists():
        raise UsageError(f"{root}: no such folder")
    keys = _Keys(root, store)
    out = Collected()
    for handle in discover_all([root], session, episodes):
        if isinstance(handle, FailedHandle):
            raise handle.error
        key = keys(Path(handle.path), handle.format, handle.id)
        try:
            if _assess_if_needed(key, handle, session, store, reassess, out, progress):
                out.keys.append(key)
        except (DqafError, OSError) as e:
            message = str(e)
            out.failures.append((key, message))
            _mark_failed(store, key, handle, message)
    return out


def _assess_if_needed(key: str, handle: Any, session: Session, store: Store, reassess: bool,
                      out: Collected, progress: Progress | None) -> bool:
    """True when ``key`` ends with a current assessment."""
    from dqaf_tui.analysis.pipeline import assess

    path = Path(handle.path)
    row = store.episode(key)
    if row is not None and row.state in _BUSY_STATES and path.is_dir() \
            and time.time() - last_change_wall(path) < QUIET_SECONDS:
        out.in_progress.append(key)
        return False
    fp = fingerprint(path)
    task, source = session.task_for(path)
    latest = store.latest_assessment(key)
    if not reassess and latest is not None and not store.needs_analysis(key, fp) \
            and not _thresholds_changed(latest.report, task):
        return True
    if progress is not None:
        progress(key)
    episode = handle.load()
    report = assess(episode, task, session.backends_for(task), session.context(source))
    store.upsert_episode(key, path, fp, episode.source_format.value, task=task.name,
                         operator=session.operator, state="analyzing")
    store.add_assessment(key, report.model_dump(mode="json"), fp)
    out.assessed.append(key)
    return True


def _mark_failed(store: Store, key: str, handle: Any, message: str) -> None:
    try:
        fp = fingerprint(handle.path)
    except OSError:
        fp = "missing"
    store.upsert_episode(key, handle.path, fp, str(handle.format), state="failed")
    store.set_state(key, "failed", message)


def collect_records(args: argparse.Namespace, task_file: Path | None = None,
                    ) -> tuple[Collected, list[EpisodeRecord]]:
    """For a command: assess what is missing under ``args.dir`` into its store (with
    ``task_file`` if given; progress and warnings on stderr) and return the records of
    the episodes found there."""
    from dqaf_tui.analytics.records import load_records
    from dqaf_tui.commands.progress import ProgressReporter

    root = Path(args.dir)
    if not root.exists():
        raise UsageError(f"{root}: no such folder")
    if not root.is_dir() and args.state_dir is None:
        raise UsageError(f"{root}: not a folder (name a state folder with --state-dir)")
    session = session_for(args, task_file)
    with Store.open(state_dir_of(args.dir, args.state_dir)) as store, \
            ProgressReporter(enabled=sys.stderr.isatty()) as progress:
        collected = collect(args.dir, session, store, reassess=args.reassess,
                            progress=progress.advance,
                            episodes=getattr(args, "episodes", None))
        for key, message in collected.failures:
            progress.warn(f"{key}: {message}")
        for key in collected.in_progress:
            progress.warn(f"{key}: still being recorded or analysed: left out")
        records = load_records(store, collected.keys)
    return collected, records
