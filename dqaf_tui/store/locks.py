"""Coordination between processes sharing one state folder: the watcher's lock and the
claims on episodes being assessed.

Both are ``flock`` locks on small files in the state folder, so the kernel releases
them when their holder exits or crashes: nothing is ever stale, and there is no
heartbeat to keep.

- ``watch.lock``: held by the one ``watch`` of the folder for as long as it watches
  (:class:`WatchLock`). A second watcher is refused with a message naming the first
  one's pid, which the holder writes into the file.
- ``claims/<digest of the key>``: held by whoever assesses that episode right now
  (:class:`EpisodeClaim`: the watcher or a batch command such as ``export``), so that
  two processes never assess one episode at the same time. The files are left in
  place when released (deleting a lock file lets two processes lock two different
  files of one name); each is empty but for the holder's pid.

A lock is held by an open file description: two :class:`WatchLock` in one process
exclude each other as two processes do.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import time
from hashlib import blake2b
from pathlib import Path
from types import TracebackType
from typing import Self

from dqaf_tui.store.rows import StoreError

WATCH_LOCK = "watch.lock"
CLAIMS_DIR = "claims"


class AlreadyWatched(StoreError):
    """Another ``watch`` holds the state folder."""


def _try_lock(path: Path, write_pid: bool = True) -> int | None:
    """An open descriptor of ``path`` holding its exclusive lock, or None when another
    holder has it; ``write_pid`` writes this process's pid into the file. Raises
    OSError when the file cannot be opened or created."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    except BaseException:
        os.close(fd)
        raise
    if not write_pid:
        return fd
    with contextlib.suppress(OSError):  # the pid is only for messages
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def holder_pid(path: Path) -> int | None:
    """The pid the holder of lock file ``path`` wrote, if it can be read."""
    try:
        text = path.read_text(encoding="ascii", errors="replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


class _Lock:
    def __init__(self, path: Path, fd: int) -> None:
        self.path = path
        self._fd: int | None = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Let the lock go. Idempotent."""
        fd, self._fd = self._fd, None
        if fd is not None:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
            os.close(fd)  # closing the last descriptor releases the flock

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


class WatchLock(_Lock):
    """The lock of the one watcher of a state folder (module docstring)."""

    @classmethod
    def acquire(cls, state_dir: Path) -> WatchLock:
        """Take ``state_dir/watch.lock``. Raises :class:`AlreadyWatched` when another
        watcher holds it, :class:`StoreError` when the file cannot be made."""
        path = Path(state_dir) / WATCH_LOCK
        try:
            fd = _try_lock(path)
        except OSError as e:
            raise StoreError(f"{path}: cannot take the watcher's lock "
                             f"({e.strerror or e})") from None
        if fd is None:
            pid = holder_pid(path)
            who = f" (pid {pid})" if pid is not None else ""
            raise AlreadyWatched(
                f"{state_dir} is already used by another dqaf-tui watch{who}: one watcher "
                "per state folder; stop that one first, or give this one another "
                "--state-dir")
        return cls(path, fd)


def claim_path(state_dir: Path, key: str) -> Path:
    """The lock file of episode ``key``'s claim."""
    digest = blake2b(key.encode("utf-8", "surrogateescape"), digest_size=16).hexdigest()
    return Path(state_dir) / CLAIMS_DIR / digest


class EpisodeClaim(_Lock):
    """A claim on one episode: held while its holder assesses it (module docstring)."""

    key: str

    @classmethod
    def take(cls, state_dir: Path, key: str, wait_s: float = 0.0,
             poll_s: float = 0.2) -> EpisodeClaim | None:
        """Claim ``key``, waiting up to ``wait_s`` seconds while another process holds
        it; None if it still does then. Raises :class:`StoreError` when the claim file
        cannot be made (a read-only state folder)."""
        path = claim_path(state_dir, key)
        deadline = time.monotonic() + max(0.0, wait_s)
        while True:
            try:
                path.parent.mkdir(exist_ok=True)
                fd = _try_lock(path)
            except OSError as e:
                raise StoreError(f"{path}: cannot claim episode {key!r} "
                                 f"({e.strerror or e})") from None
            if fd is not None:
                claim = cls(path, fd)
                claim.key = key
                return claim
            if time.monotonic() >= deadline:
                return None
            time.sleep(poll_s)

    @staticmethod
    def is_claimed(state_dir: Path, key: str) -> bool:
        """Whether some holder (this process included) claims ``key`` now."""
        path = claim_path(state_dir, key)
        if not path.exists():
            return False
        try:
            fd = _try_lock(path, write_pid=False)
        except OSError:
            return False
        if fd is None:
            return True
        os.close(fd)
        return False
