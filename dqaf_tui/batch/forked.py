"""The local executor: the chunks in this process, or in forked worker processes.

- ``jobs``: without models, the chunks are assessed in that many worker processes,
  forked after the tasks, their references and backends are prepared, so they are read
  once. Default (0): one per CPU (at most :data:`MAX_JOBS`) for :data:`PARALLEL_FROM`
  or more episodes, else 1; always 1 when a model server is used (model clients and
  their connections are not shared across a fork) or where ``fork`` is missing.
  Reading an xr_teleoperate episode is mostly JSON parsing, so a folder of many
  episodes is CPU-bound.
- **Workers die with their parent**: on Linux each worker asks the kernel for SIGKILL
  when the thread that forked it ends (``prctl(PR_SET_PDEATHSIG)``; the pool forks
  from the caller's thread), so a SIGKILL of the command leaves no orphan behind; a
  worker whose parent is already gone when it starts exits at once.
- **Stopped early** (Ctrl-C, SIGTERM made an interrupt, the caller closing the
  iterator): the chunks not started are cancelled and the workers end after the one
  they are on (at most two chunks each). They are not killed: a worker killed while
  it sends a result would leave half a message in the pool's pipe, and the pool's
  thread would wait for the rest forever.
- A worker that dies on its own leaves the rest to this process (with a warning).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

from dqaf_tui.batch.chunks import Result, assess_chunk, chunks, prepare, sequential
from dqaf_tui.session import Session

if TYPE_CHECKING:
    from dqaf_tui.handles import Handle

PARALLEL_FROM = 8
MAX_JOBS = 8
#: ``prctl`` option: the signal sent to this process when its parent thread ends.
PR_SET_PDEATHSIG = 1

#: What the forked workers inherit: the session (task, references, backends) and the
#: episode handles, which hold closures and cannot be pickled.
_SHARED: tuple[Session, Sequence[Handle]] | None = None


def available_cpus() -> int:
    """CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def default_jobs(n: int) -> int:
    """Worker processes for ``n`` episodes without ``jobs``: one per CPU (at most
    ``MAX_JOBS``) from ``PARALLEL_FROM`` episodes on, else 1."""
    return min(available_cpus(), MAX_JOBS, n) if n >= PARALLEL_FROM else 1


def _worker_count(requested: int, session: Session, n: int) -> int:
    """``jobs`` as given, or the default (module docstring); 1 without ``fork``.
    ``multiprocessing`` is imported only when more than one worker is possible."""
    if n < 2 or requested == 1 or session.models.enabled \
            or not sys.platform.startswith("linux"):
        return 1  # model clients and their connections are not shared across a fork
    import multiprocessing

    if "fork" not in multiprocessing.get_all_start_methods():
        return 1
    return min(requested, n) if requested else default_jobs(n)


def die_with_parent(parent: int) -> None:
    """Ask the kernel to SIGKILL this process when its parent thread ends (Linux
    ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` through libc); exit now if the parent
    ``parent`` is gone already (it died between the fork and this call)."""
    import ctypes

    with contextlib.suppress(OSError, AttributeError):  # no prctl: the check below only
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)


def _worker_init(parent: int) -> None:
    """Workers die with their parent, leave Ctrl-C and SIGTERM to it (sent to the whole
    process group, by a terminal or a service manager, they would kill a worker in the
    middle of sending a result: the parent stops them between chunks), and print
    nothing: their results go back to the parent, and their copies of stdout/stderr
    stay untouched."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    sys.stdout = sys.stderr = open(os.devnull, "w")  # noqa: SIM115 (until os._exit)


def _work(bounds: tuple[int, int]) -> list[Result]:
    assert _SHARED is not None
    session, handles = _SHARED
    return assess_chunk(session, handles[bounds[0]:bounds[1]])


def _parallel(session: Session, handles: Sequence[Handle], jobs: int) -> Iterator[Result]:
    """Start ``jobs`` forked workers on every episode now; the iterator yields the
    results in input order (module docstring: early stops, dead workers)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    global _SHARED
    prepare(session, handles)  # read tasks and references once, before the fork
    _SHARED = (session, handles)
    sys.stdout.flush()
    sys.stderr.flush()
    pool = ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("fork"),
                               initializer=_worker_init, initargs=(os.getpid(),))
    results = pool.map(_work, chunks(len(handles), jobs))  # submits all: the forks happen

    def collect() -> Iterator[Result]:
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
            pool.shutdown(wait=True, cancel_futures=True)
            _SHARED = None
            yield from sequential(session, handles[done:])
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            _SHARED = None

    return collect()


def assess_handles(session: Session, handles: Sequence[Handle], jobs: int = 0
                   ) -> Iterator[Result]:
    """The result of every handle, in input order (module docstring). With several
    workers they are forked before this returns, so anything the caller starts after
    it (a progress line, a thread) is not in them."""
    workers = _worker_count(jobs, session, len(handles))
    if workers > 1:
        return _parallel(session, handles, workers)
    return sequential(session, handles)
