"""The episodes of the paths a command names, as handles to load one at a time.

:func:`discover_all` finds them with each path's task (its robot and MCAP topics,
from the session) and keeps ``--episodes`` (an :class:`EpisodeSelection`) of each
LeRobot dataset. A path that holds no episode becomes a :class:`FailedHandle`, so
that the caller reports it in its place among the results.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from dqaf_tui.episode import Episode
from dqaf_tui.errors import DqafError
from dqaf_tui.session import Session
from dqaf_tui.sources.selection import EpisodeSelection, select_episodes

if TYPE_CHECKING:
    from dqaf_tui.sources.detect import EpisodeHandle


class Handle(Protocol):
    """What assessing reads of a handle (``batch``): an episode found
    (``sources.detect.EpisodeHandle``) or a path that yields none (:class:`FailedHandle`)."""

    @property
    def id(self) -> str: ...

    @property
    def path(self) -> Path: ...

    def load(self) -> Episode: ...


@dataclass
class FailedHandle:
    """A path that yields no episode: loading it raises the discovery error."""

    id: str
    path: Path
    error: DqafError
    format: str = "unknown"

    def load(self) -> Episode:
        raise self.error


def discover_all(paths: Sequence[Path], session: Session,
                 episodes: EpisodeSelection | None = None, *, follow_links: bool = False,
                 ) -> Iterator[EpisodeHandle | FailedHandle]:
    """Episode handles of every path in order; a path without episodes yields a
    handle whose ``load`` raises the error that lists what was looked for (its id and
    path printable: ``sources.detect.printable``). ``episodes`` (``--episodes``)
    filters each path's handles (``select_episodes``); a selection the path cannot
    satisfy raises :class:`UsageError`. ``follow_links`` (``--follow-links``) follows
    symbolic links out of each path (``sources.detect``: by default they are not)."""
    from dqaf_tui.sources.detect import discover, printable

    for path in paths:
        try:
            task, _ = session.task_for(path)
            topics = task.mcap
            found = discover(path, robot_hint=task.robot, mcap_topics=topics,
                             follow_links=follow_links)
        except DqafError as e:
            shown = Path(printable(path))
            yield FailedHandle(id=shown.name or str(shown), path=shown, error=e)
            continue
        yield from select_episodes(found, episodes, path)
