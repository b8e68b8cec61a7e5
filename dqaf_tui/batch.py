"""Assessing many episodes at once: in chunks, and in forked worker processes.

:func:`assess_handles` gives the result of every episode handle in input order (its
report, or a :class:`~dqaf_tui.report.ReadFailure` naming it), the same in any case:

- Episodes are taken in chunks of up to :data:`CHUNK`: read, then the episodes of one
  task assessed together (``assess_many``: the kinematic progress of all of them in
  one alignment pass), which gives the same reports as one at a time, faster.
- ``jobs``: without models, the chunks are assessed in that many worker processes,
  forked after the tasks, their references and backends are prepared, so they are read
  once. Default (0): one per CPU (at most :data:`MAX_JOBS`) for :data:`PARALLEL_FROM`
  or more episodes, else 1; always 1 when a model server is used (model clients and
  their connections are not shared across a fork) or where ``fork`` is missing.
  Reading an xr_teleoperate episode is mostly JSON parsing, so a folder of many
  episodes is CPU-bound.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

from dqaf_tui.errors import DqafError
from dqaf_tui.report import Assessment, ReadFailure
from dqaf_tui.session import Session

if TYPE_CHECKING:
    from dqaf_tui.episode import Episode
    from dqaf_tui.handles import Handle
    from dqaf_tui.task import Task

PARALLEL_FROM = 8
MAX_JOBS = 8
#: Most episodes assessed together (read, then aligned in one pass).
CHUNK = 16

#: What the forked workers inherit: the session (task, references, backends) and the
#: episode handles, which hold closures and cannot be pickled.
_SHARED: tuple[Session, Sequence[Handle]] | None = None


def _failure(handle: Handle, error: DqafError) -> ReadFailure:
    return ReadFailure(episode={"id": handle.id, "path": str(handle.path)}, error=str(error))


def _assessed(session: Session, handle: Handle, task: Task, source: str, episode: Episode
              ) -> Assessment | ReadFailure:
    """One episode already read, assessed on its own (a failure names it)."""
    from dqaf_tui.analysis.pipeline import assess

    try:
        return assess(episode, task, session.backends_for(task), session.context(source))
    except DqafError as e:
        return _failure(handle, e)


def _assess_chunk(session: Session, handles: Sequence[Handle]
                  ) -> list[Assessment | ReadFailure]:
    """The result of each handle, in order: its report, or a failure naming it; the
    episodes of one task are assessed together (``assess_many``: one alignment pass)."""
    from dqaf_tui.analysis.pipeline import assess_many

    out: list[Assessment | ReadFailure | None] = [None] * len(handles)
    groups: dict[int, tuple[Task, str, list[tuple[int, Episode]]]] = {}
    for i, h in enumerate(handles):
        try:
            task, source = session.task_for(h.path)
            groups.setdefault(id(task), (task, source, []))[2].append((i, h.load()))
        except DqafError as e:
            out[i] = _failure(h, e)
    for task, source, items in groups.values():
        reports: Sequence[Assessment | ReadFailure]
        try:
            reports = assess_many([ep for _, ep in items], task, session.backends_for(task),
                                  session.context(source))
        except DqafError:  # one of them cannot be assessed: each on its own says which
            reports = [_assessed(session, handles[i], task, source, ep) for i, ep in items]
        for (i, _), rep in zip(items, reports, strict=True):
            out[i] = rep
    return [r for r in out if r is not None]


def _sequential(session: Session, handles: Sequence[Handle]
                ) -> Iterator[Assessment | ReadFailure]:
    """Every handle's result in this process, chunk by chunk."""
    for a, b in _chunks(len(handles), 1):
        yield from _assess_chunk(session, handles[a:b])


def _chunks(n: int, workers: int) -> list[tuple[int, int]]:
    """``[start, stop)`` bounds of consecutive chunks: at most ``CHUNK`` episodes, and at
    least 4 chunks per worker so that the workers finish together."""
    size = max(1, min(CHUNK, -(-n // (4 * workers))))
    return [(a, min(a + size, n)) for a in range(0, n, size)]


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _worker_count(requested: int, session: Session, n: int) -> int:
    """``jobs`` as given, or the default (module docstring); 1 without ``fork``."""
    import multiprocessing

    if n < 2 or session.models.enabled or not sys.platform.startswith("linux") \
            or "fork" not in multiprocessing.get_all_start_methods():
        return 1  # model clients and their connections are not shared across a fork
    return min(requested, n) if requested else default_jobs(n)


def default_jobs(n: int) -> int:
    """Worker processes for ``n`` episodes without ``jobs``: one per CPU (at most
    ``MAX_JOBS``) from ``PARALLEL_FROM`` episodes on, else 1."""
    return min(available_cpus(), MAX_JOBS, n) if n >= PARALLEL_FROM else 1


def _worker_init() -> None:
    """Workers leave Ctrl-C to the parent, which stops them, and print nothing: their
    results go back to the parent, and their copies of stdout/stderr stay untouched."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    sys.stdout = sys.stderr = open(os.devnull, "w")  # noqa: SIM115 (until os._exit)


def _work(bounds: tuple[int, int]) -> list[Assessment | ReadFailure]:
    assert _SHARED is not None
    session, handles = _SHARED
    return _assess_chunk(session, handles[bounds[0]:bounds[1]])


def _parallel(session: Session, handles: Sequence[Handle], jobs: int
              ) -> Iterator[Assessment | ReadFailure]:
    """Start ``jobs`` forked workers on every episode now; the iterator yields the
    results in input order. A worker that dies leaves the rest to this process."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    global _SHARED
    for h in handles:  # read tasks and references once, before the fork
        with contextlib.suppress(DqafError):  # else the worker reports it
            session.backends_for(session.task_for(h.path)[0])
    _SHARED = (session, handles)
    sys.stdout.flush()
    sys.stderr.flush()
    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork"),
                               initializer=_worker_init)
    results = pool.map(_work, _chunks(len(handles), jobs))  # submits all: the forks happen

    def collect() -> Iterator[Assessment | ReadFailure]:
        global _SHARED
        done = 0
        try:
            for chunk in results:
                for res in chunk:
                    done += 1
                    yield res
        except BrokenProcessPool:
            print("warning: a worker process died: assessing the rest in this process",
                  file=sys.stderr)
            yield from _sequential(session, handles[done:])
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            _SHARED = None

    return collect()


def assess_handles(session: Session, handles: Sequence[Handle], jobs: int = 0
                   ) -> Iterator[Assessment | ReadFailure]:
    """The result of every handle, in input order (module docstring). With several
    workers they are forked before this returns, so anything the caller starts after
    it (a progress line, a thread) is not in them."""
    workers = _worker_count(jobs, session, len(handles))
    if workers > 1:
        return _parallel(session, handles, workers)
    return _sequential(session, handles)
