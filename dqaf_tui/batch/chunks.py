"""The per-episode work of a batch, the same wherever it runs: chunks of handles in,
their results out, in order.

A chunk is read, then the episodes of one task are assessed together (``assess_many``:
the kinematic progress of all of them in one alignment pass), which gives the same
reports as one at a time, faster. :func:`assess_chunk` is what a forked worker, a Ray
task and this process run alike; it needs the session (tasks, references, backends)
and the handles, nothing else: no store, no output.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING

from dqaf_tui.errors import DqafError
from dqaf_tui.report import Assessment, ReadFailure
from dqaf_tui.session import Session

if TYPE_CHECKING:
    from concurrent.futures import Executor

    from dqaf_tui.episode import Episode
    from dqaf_tui.handles import Handle
    from dqaf_tui.task import Task

#: Most episodes assessed together (read, then aligned in one pass).
CHUNK = 16

Result = Assessment | ReadFailure


def failure(handle: Handle, error: DqafError) -> ReadFailure:
    """The result of an episode that cannot be read or assessed: it names the episode."""
    return ReadFailure(episode={"id": handle.id, "path": str(handle.path)}, error=str(error))


def _assessed(session: Session, handle: Handle, task: Task, source: str, episode: Episode
              ) -> Result:
    """One episode already read, assessed on its own (a failure names it)."""
    from dqaf_tui.analysis.pipeline import assess

    try:
        return assess(episode, task, session.backends_for(task), session.context(source))
    except DqafError as e:
        return failure(handle, e)


#: How a handle of a chunk is read when its turn comes: the callable that gives its
#: episode (or raises), or the exception its reading raised when it started.
Reading = Callable[[], "Episode"] | Exception


def start_chunk(handles: Sequence[Handle], ahead: Executor | None) -> list[Reading]:
    """Start reading the chunk's LeRobot episodes before their turn: their rows are
    read and their videos demuxed now, and with ``ahead`` (a pool of one thread) the
    videos' first frames are decoded there while this thread goes on
    (``EpisodeHandle.load_soon``). Any other handle, or without ``ahead``, is read at
    its turn. An error is kept for its turn, so that the results come in order."""
    from dqaf_tui.sources.detect import EpisodeHandle

    out: list[Reading] = []
    for h in handles:
        if ahead is None or not isinstance(h, EpisodeHandle):
            out.append(h.load)
            continue
        try:
            out.append(h.load_soon(ahead))
        except Exception as e:  # raised at its turn: a read error, or a bug, in order
            out.append(e)
    return out


def assess_chunk(session: Session, handles: Sequence[Handle],
                 reading: Sequence[Reading] | None = None) -> list[Result]:
    """The result of each handle, in order: its report, or a failure naming it; the
    episodes of one task are assessed together (``assess_many``: one alignment pass).
    ``reading``: how each handle is read (:func:`start_chunk`; default: ``load()`` at
    its turn). Either way the episodes are complete before any is assessed, and the
    results are the same."""
    from dqaf_tui.analysis.pipeline import assess_many

    loads = list(reading) if reading is not None else [h.load for h in handles]
    out: list[Result | None] = [None] * len(handles)
    groups: dict[int, tuple[Task, str, list[tuple[int, Episode]]]] = {}
    for i, h in enumerate(handles):
        try:
            task, source = session.task_for(h.path)
            items = groups.setdefault(id(task), (task, source, []))[2]
            load = loads[i]
            if isinstance(load, Exception):
                raise load
            items.append((i, load()))
        except DqafError as e:
            out[i] = failure(h, e)
    for task, source, items in groups.values():
        reports: Sequence[Result]
        try:
            reports = assess_many([ep for _, ep in items], task, session.backends_for(task),
                                  session.context(source))
        except DqafError:  # one of them cannot be assessed: each on its own says which
            reports = [_assessed(session, handles[i], task, source, ep) for i, ep in items]
        for (i, _), rep in zip(items, reports, strict=True):
            out[i] = rep
    return [r for r in out if r is not None]


def chunks(n: int, workers: int) -> list[tuple[int, int]]:
    """``[start, stop)`` bounds of consecutive chunks of ``n`` handles: at most
    :data:`CHUNK` episodes, and at least 4 chunks per worker so that the workers finish
    together: size = max(1, min(CHUNK, ceil(n / (4 * workers))))."""
    size = max(1, min(CHUNK, -(-n // (4 * max(1, workers)))))
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def sequential(session: Session, handles: Sequence[Handle]) -> Iterator[Result]:
    """Every handle's result in this process, chunk by chunk. Where this process may
    run on more than one CPU, the next chunk's LeRobot episodes are read
    (:func:`start_chunk`) before this one is assessed, and their videos' first frames
    decoded (FFmpeg, outside Python's lock) on a thread of their own while this one
    is. The same results, in the same order; the thread ends with the iterator."""
    from concurrent.futures import ThreadPoolExecutor

    bounds = chunks(len(handles), 1)
    ahead = ThreadPoolExecutor(1, thread_name_prefix="dqaf-read-ahead") \
        if _cpus() > 1 and bounds else None
    try:
        reading = start_chunk(handles[slice(*bounds[0])], ahead) if bounds else []
        for k, (a, b) in enumerate(bounds):
            current = reading
            if k + 1 < len(bounds):
                reading = start_chunk(handles[slice(*bounds[k + 1])], ahead)
            yield from assess_chunk(session, handles[a:b], current)
    finally:
        if ahead is not None:
            ahead.shutdown(wait=True, cancel_futures=True)


def _cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def prepare(session: Session, handles: Sequence[Handle]) -> None:
    """Resolve every handle's task and build its backends once, in this process, before
    the work is handed out (so that the session's notes are complete here and a worker
    finds them ready). A handle whose task cannot be read is left to its worker, which
    reports it."""
    import contextlib

    for h in handles:
        with contextlib.suppress(DqafError):
            session.backends_for(session.task_for(h.path)[0])
