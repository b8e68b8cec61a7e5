"""Make sure every episode under a folder has a current assessment in the store.

``report``, ``validate`` and ``export`` use the assessments already in the store of the
folder's state directory (``DIR/.dqaf`` or ``--state-dir``) and assess whatever is
missing or outdated, the way ``analyze`` assesses (same Session, same ``assess``) and
storing it the way the watcher does (``upsert_episode(..., state=ANALYZING)`` then
``add_assessment``).

- **Episodes**: everything :func:`dqaf_tui.sources.detect.discover` finds under DIR;
  with ``--episodes`` only those episodes of the LeRobot dataset(s) there
  (``dqaf_tui.sources.selection``: a usage error when DIR holds other episodes or
  lacks an index), so the command's results cover those episodes only.
- **Key**: the key the store already has for that path (so a sub-folder of a watched
  tree reuses the watcher's keys), else the path relative to DIR (``store.episode_key``,
  as the watcher names it); an episode of a LeRobot dataset is ``<dataset>/<episode id>``.
- **Outdated**: the content fingerprint or the report layout changed
  (``Store.needs_analysis``), or the thresholds the task resolves to now differ from
  those stored in the report (e.g. the task was calibrated since), or ``--reassess``.
- **In progress**: an episode the store marks ``recording``/``analyzing`` whose files
  changed in the last :data:`QUIET_SECONDS` is left to the watcher and not counted.
- An episode that cannot be read is marked ``failed`` with its reason and left out.

The commands' side (options, progress on stderr, the records) is
:mod:`dqaf_tui.commands.collect`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dqaf_tui.episode import EpisodeState, SourceFormat
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.handles import FailedHandle, discover_all
from dqaf_tui.session import Session
from dqaf_tui.sources.recorder_activity import last_change_wall
from dqaf_tui.store import Store, episode_key
from dqaf_tui.task import Task

if TYPE_CHECKING:
    from dqaf_tui.sources.detect import EpisodeHandle
    from dqaf_tui.sources.selection import EpisodeSelection

QUIET_SECONDS = 30.0
_BUSY_STATES = (EpisodeState.RECORDING, EpisodeState.ANALYZING)
_THRESHOLD_FIELDS = ("source", "values", "spreads", "segment_values", "segment_spreads")

Progress = Callable[[str], None]


@dataclass
class Collected:
    """What :func:`collect` found and did. ``keys``: the episodes under DIR that have a
    current assessment, in discovery order."""

    keys: list[str] = field(default_factory=list)
    assessed: list[str] = field(default_factory=list)
    failures: list[tuple[str, str]] = field(default_factory=list)
    in_progress: list[str] = field(default_factory=list)


def _thresholds_changed(report: dict[str, Any], task: Task) -> bool:
    from dqaf_tui.analysis.thresholds import resolve

    now = resolve(task).report_info().model_dump(mode="json")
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
        rel = episode_key(self.root, path)
        if fmt is SourceFormat.LEROBOT:
            return ident if rel == "." else f"{rel}/{ident}"
        return rel


def collect(root: Path, session: Session, store: Store, *, reassess: bool = False,
            progress: Progress | None = None,
            episodes: EpisodeSelection | None = None) -> Collected:
    """Assess into ``store`` every episode under ``root`` (of ``episodes`` if given)
    without a current assessment (see the module docstring). Raises DqafError when
    ``root`` holds no episode, UsageError when ``episodes`` cannot be selected there."""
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


def _assess_if_needed(key: str, handle: EpisodeHandle, session: Session, store: Store,
                      reassess: bool, out: Collected, progress: Progress | None) -> bool:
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
                         operator=session.operator, state=EpisodeState.ANALYZING)
    store.add_assessment(key, report.model_dump(mode="json"), fp)
    out.assessed.append(key)
    return True


def _mark_failed(store: Store, key: str, handle: EpisodeHandle, message: str) -> None:
    try:
        fp = fingerprint(handle.path)
    except OSError:
        fp = "missing"
    store.upsert_episode(key, handle.path, fp, str(handle.format), state=EpisodeState.FAILED)
    store.set_state(key, EpisodeState.FAILED, message)

