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
- **Claims**: an episode to assess is claimed first (``Store.claim``), so a watcher or
  another command on the same state folder does not assess it at the same time; one
  claimed elsewhere counts as in progress. Claims end when the results are stored.
- **Who assesses**: :func:`plan` lists the episodes to assess; an :data:`Assessor`
  (this process one by one, or the command's executor: forked workers, Ray tasks)
  returns their results in order; :func:`store_results` stores each as it comes. The
  store is written by the caller only.

The commands' side (options, progress on stderr, the records) is
:mod:`dqaf_tui.commands.collect`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dqaf_tui.episode import EpisodeState, SourceFormat
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.handles import FailedHandle, Handle, discover_all
from dqaf_tui.report import Assessment, ReadFailure
from dqaf_tui.session import Session
from dqaf_tui.sources.recorder_activity import last_change_wall
from dqaf_tui.store import Store, episode_key
from dqaf_tui.store.locks import EpisodeClaim
from dqaf_tui.task import Task

if TYPE_CHECKING:
    from dqaf_tui.sources.detect import EpisodeHandle
    from dqaf_tui.sources.selection import EpisodeSelection

QUIET_SECONDS = 30.0
_BUSY_STATES = (EpisodeState.RECORDING, EpisodeState.ANALYZING)
_THRESHOLD_FIELDS = ("source", "values", "spreads", "segment_values", "segment_spreads")

Progress = Callable[[str], None]
#: Assesses episodes for :func:`collect`: one result per handle, in their order (the
#: command's executor, ``dqaf_tui.batch``; it writes nothing).
Assessor = Callable[[Session, Sequence[Handle]], Iterator[Assessment | ReadFailure]]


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


@dataclass
class _Pending:
    """An episode to assess: its key, its handle, and the fingerprint it is read at."""

    key: str
    handle: EpisodeHandle
    fp: str
    task: Task
    claim: EpisodeClaim | None = None


@dataclass
class Refresh:
    """What :func:`plan` found: the episodes to assess (``handles``, in discovery
    order, for an :data:`Assessor`) and the bookkeeping :func:`store_results` ends."""

    order: list[str] = field(default_factory=list)
    current: set[str] = field(default_factory=set)
    pending: list[_Pending] = field(default_factory=list)
    collected: Collected = field(default_factory=Collected)

    @property
    def handles(self) -> list[EpisodeHandle]:
        return [p.handle for p in self.pending]

    def release(self) -> None:
        """End every claim still held. Idempotent."""
        for p in self.pending:
            if p.claim is not None:
                p.claim.release()


def plan(root: Path, session: Session, store: Store, *, reassess: bool = False,
         episodes: EpisodeSelection | None = None, follow_links: bool = False) -> Refresh:
    """Which episodes under ``root`` (of ``episodes`` if given) lack a current
    assessment (module docstring); those in progress and those that cannot be
    fingerprinted are noted (the latter marked failed). Raises DqafError when ``root``
    holds no episode, UsageError when ``episodes`` cannot be selected there.
    ``follow_links``: follow symbolic links that lead out of ``root``."""
    root = Path(root).resolve()
    if not root.exists():
        raise UsageError(f"{root}: no such folder")
    keys = _Keys(root, store)
    out = Refresh()
    try:
        for handle in discover_all([root], session, episodes, follow_links=follow_links):
            if isinstance(handle, FailedHandle):
                raise handle.error
            key = keys(Path(handle.path), handle.format, handle.id)
            out.order.append(key)
            try:
                _classify(key, handle, session, store, reassess, out)
            except (DqafError, OSError) as e:
                message = str(e)
                out.collected.failures.append((key, message))
                _mark_failed(store, key, handle, message)
    except BaseException:
        out.release()
        raise
    return out


def _classify(key: str, handle: EpisodeHandle, session: Session, store: Store,
              reassess: bool, out: Refresh) -> None:
    """Note ``key`` as in progress, current, or to assess (claimed)."""
    if handle.refused is not None:
        raise handle.refused
    path = Path(handle.path)
    row = store.episode(key)
    if row is not None and row.state in _BUSY_STATES and path.is_dir() \
            and time.time() - last_change_wall(path) < QUIET_SECONDS:
        out.collected.in_progress.append(key)
        return
    fp = fingerprint(path)
    task, _ = session.task_for(path)
    latest = store.latest_assessment(key)
    if not reassess and latest is not None and not store.needs_analysis(key, fp) \
            and not _thresholds_changed(latest.report, task):
        out.current.add(key)
        return
    claim = None if store.read_only else store.claim(key)
    if claim is None and not store.read_only:  # another process assesses it now
        out.collected.in_progress.append(key)
        return
    out.pending.append(_Pending(key, handle, fp, task, claim))


def one_by_one(session: Session, handles: Sequence[Handle]
               ) -> Iterator[Assessment | ReadFailure]:
    """The default :data:`Assessor`: each episode read and assessed in this process, in
    order; one that cannot be gives a failure naming it."""
    from dqaf_tui.analysis.pipeline import assess

    for handle in handles:
        try:
            task, source = session.task_for(handle.path)
            yield assess(handle.load(), task, session.backends_for(task),
                         session.context(source))
        except (DqafError, OSError) as e:
            yield ReadFailure(episode={"id": handle.id, "path": str(handle.path)},
                              error=str(e))


def store_results(refresh: Refresh, results: Iterable[Assessment | ReadFailure],
                  session: Session, store: Store, progress: Progress | None = None
                  ) -> Collected:
    """Store each pending episode's result as it comes (``results``: one per
    ``refresh.handles``, in their order): its assessment, or its failure (marked
    failed). The store is written here, by the caller, never by whoever assessed."""
    out = refresh.collected
    done = set(refresh.current)
    count = 0
    try:
        for pending, result in zip(refresh.pending, results, strict=False):
            count += 1
            key, handle = pending.key, pending.handle
            if progress is not None:
                progress(key)
            if isinstance(result, ReadFailure):
                out.failures.append((key, result.error))
                _mark_failed(store, key, handle, result.error)
            else:
                store.upsert_episode(key, handle.path, pending.fp, result.episode.format,
                                     task=pending.task.name, operator=session.operator,
                                     state=EpisodeState.ANALYZING)
                store.add_assessment(key, result.model_dump(mode="json"), pending.fp)
                out.assessed.append(key)
                done.add(key)
            if pending.claim is not None:
                pending.claim.release()
    finally:
        refresh.release()
    if count != len(refresh.pending):
        raise DqafError(f"{len(refresh.pending)} episodes to assess, {count} results")
    out.keys = [k for k in refresh.order if k in done]
    return out


def collect(root: Path, session: Session, store: Store, *, reassess: bool = False,
            progress: Progress | None = None,
            episodes: EpisodeSelection | None = None,
            assessor: Assessor | None = None, follow_links: bool = False) -> Collected:
    """Assess into ``store`` every episode under ``root`` (of ``episodes`` if given)
    without a current assessment (see the module docstring): :func:`plan`, then
    ``assessor`` (default :func:`one_by_one`; a command passes its executor's), then
    :func:`store_results`. Raises as :func:`plan` does."""
    refresh = plan(root, session, store, reassess=reassess, episodes=episodes,
                   follow_links=follow_links)
    results = (assessor or one_by_one)(session, refresh.handles)
    return store_results(refresh, results, session, store, progress)


def _mark_failed(store: Store, key: str, handle: EpisodeHandle, message: str) -> None:
    try:
        fp = fingerprint(handle.path)
    except OSError:
        fp = "missing"
    store.upsert_episode(key, handle.path, fp, str(handle.format), state=EpisodeState.FAILED)
    store.set_state(key, EpisodeState.FAILED, message)

