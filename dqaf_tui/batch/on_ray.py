"""The Ray executor: the chunks of a batch as Ray tasks, on a cluster or a local Ray.

Ray is an optional extra (``pip install -e '.[ray]'``), imported only here and only
when this executor is chosen; without it the command stops with that one line.

- **Where**: ``address`` (``--ray-address``) names an existing cluster (``HOST:PORT``
  of its head; ``auto``: ``$RAY_ADDRESS`` or the cluster ``ray start`` began on this
  machine; ``ray://HOST:10001`` through Ray Client). None: a new local Ray with
  ``workers`` CPUs (default: this machine's), shut down at the end. A Ray this
  process has initialised already (``ray.init`` by the caller) is used as it is and
  left running.
- **What travels**: the session once (``ray.put``), without its backends (model
  clients are not shared between processes): each worker process builds them once per
  task from the task and the references shipped with it, and keeps them for the
  run's later chunks. Each task gets one chunk of handles (their loaders are closures
  over a path) and returns that chunk's results. Workers read the episodes themselves,
  at the caller's paths (relative ones from the caller's working directory): on a
  cluster the recordings must be mounted at the same place on every node, and
  dqaf-tui (same version) installed there.
- **Order and flow**: chunks as in ``batch.chunks``; at most ``2 x workers`` of them
  in flight; results are yielded in input order as soon as the oldest chunk is back,
  so the caller streams them and memory stays bounded for any number of episodes.
  The reports are those of the local executor (the same ``assess_chunk``).
- **The caller alone writes**: tasks return results; they open no store, write no file.
- A chunk whose task fails (after Ray's own retries when a worker dies) is assessed
  in this process, with a warning; stopped early, pending tasks are cancelled.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import logging
import os
import signal
import sys
import threading
import uuid
from collections import deque
from collections.abc import Iterator, Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any

from dqaf_tui.batch.chunks import Result, assess_chunk, chunks, prepare
from dqaf_tui.batch.forked import available_cpus
from dqaf_tui.errors import DqafError
from dqaf_tui.session import Session

if TYPE_CHECKING:
    from dqaf_tui.handles import Handle

INSTALL_HINT = "pip install -e '.[ray]'"
#: Chunks in flight per worker: one running, one waiting to start.
IN_FLIGHT_PER_WORKER = 2
#: How long a cluster's address may take to accept a connection.
CONNECT_TIMEOUT_S = 10.0

#: In a Ray worker process: the session of the run it last worked for, by token.
_WORKER_SESSION: tuple[str, Session] | None = None


def missing_ray() -> DqafError:
    """The error of the Ray executor without Ray: one line that says how to install it."""
    return DqafError(f"--executor ray needs Ray, which is not installed: {INSTALL_HINT}")


def import_ray() -> ModuleType:
    """The ``ray`` module, or :func:`missing_ray`'s error. Imported by name: Ray's API
    is used untyped here (``Any``), so the type checker need not read Ray's sources,
    nor have Ray installed."""
    try:
        return importlib.import_module("ray")
    except ImportError:
        raise missing_ray() from None


def _first_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def _unreachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> str | None:
    """Why ``HOST:PORT`` (or ``ray://HOST:PORT``) takes no TCP connection within
    ``timeout`` seconds, or None when it does (or names no port: ``auto``). Ray itself
    retries an address that does not answer for many minutes."""
    import socket

    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        return None
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        return e.strerror or type(e).__name__
    return None


def _connect(ray: Any, address: str | None, workers: int) -> bool:
    """Join the cluster at ``address`` or start a local Ray (module docstring); True
    when this call started or joined it (then :func:`assess_on_ray` leaves it at the
    end). ``ray.init`` replaces the SIGTERM handler: the caller's is put back."""
    if ray.is_initialized():
        return False
    if address is not None and (why := _unreachable(address)) is not None:
        raise DqafError(f"--ray-address {address}: no Ray cluster answers there ({why})")
    main = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGTERM) if main else None
    options: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address is None:
        options.update(address="local", num_cpus=workers or available_cpus(),
                       include_dashboard=False)
    else:
        options["address"] = address
    try:
        ray.init(**options)
    except Exception as e:  # ConnectionError, ValueError, RuntimeError: one line
        where = f"--ray-address {address}" if address else "a local Ray"
        raise DqafError(f"{where}: cannot start or join Ray ({_first_line(e)})") from None
    finally:
        if main and previous is not None:
            signal.signal(signal.SIGTERM, previous)
    return True


def _run_chunk(token: str, box: list[Any], cwd: str, handles: Sequence[Handle]
               ) -> list[Result]:
    """A Ray task: one chunk's results. ``box`` holds the session's object reference
    (in a list, so Ray hands it over unresolved: it is fetched once per worker and
    run, by ``token``); ``cwd``: the caller's working directory, for relative paths."""
    global _WORKER_SESSION
    if _WORKER_SESSION is None or _WORKER_SESSION[0] != token:
        _WORKER_SESSION = (token, import_ray().get(box[0]))
    if cwd != os.getcwd() and os.path.isdir(cwd):
        os.chdir(cwd)
    return assess_chunk(_WORKER_SESSION[1], handles)


def _worker_count(ray: Any, workers: int) -> int:
    if workers:
        return workers
    cpus = ray.cluster_resources().get("CPU", 1)
    return max(1, int(cpus))


def assess_on_ray(session: Session, handles: Sequence[Handle], *,
                  address: str | None = None, workers: int = 0) -> Iterator[Result]:
    """The result of every handle, in input order, from Ray tasks (module docstring).
    Ray is imported now (a DqafError without it); the cluster is joined or started
    when the iteration begins."""
    ray: Any = import_ray()
    prepare(session, handles)  # notes and unreadable references, here, once

    def results() -> Iterator[Result]:
        ray_error: type[Exception] = importlib.import_module("ray.exceptions").RayError
        started = _connect(ray, address, workers)
        pending: deque[tuple[tuple[int, int], Any]] = deque()
        try:
            n_workers = _worker_count(ray, workers)
            shipped = dataclasses.replace(session, _backends={}, notes=[])
            box = [ray.put(shipped)]
            token, cwd = uuid.uuid4().hex, os.getcwd()
            remote = ray.remote(num_cpus=1)(_run_chunk)
            todo = iter(chunks(len(handles), n_workers))

            def submit() -> None:
                for a, b in todo:
                    pending.append(((a, b), remote.remote(token, box, cwd, list(handles[a:b]))))
                    if len(pending) >= IN_FLIGHT_PER_WORKER * n_workers:
                        return

            submit()
            while pending:
                (a, b), ref = pending.popleft()
                submit()
                try:
                    chunk: list[Result] = ray.get(ref)
                except ray_error as e:
                    print(f"warning: a Ray task failed ({_first_line(e)}): assessing its "
                          f"{b - a} episodes in this process", file=sys.stderr)
                    chunk = assess_chunk(session, handles[a:b])
                yield from chunk
        finally:
            for _, ref in pending:
                with contextlib.suppress(Exception):  # finished meanwhile, or Ray is gone
                    ray.cancel(ref)
            if started:
                ray.shutdown()

    return results()
