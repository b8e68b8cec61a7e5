"""The connection under the Store: opening, transactions, thread and durability rules.

Durability. The file is in WAL mode. Ordinary writes (episodes, states, assessments)
run with ``synchronous=NORMAL``: a commit survives the program being killed, and after
a power cut the database is intact but may have lost its last commits, which only
costs re-analysing those episodes (their fingerprints no longer match). Decisions are
the operator's work and cannot be re-derived, so their transactions run with
``synchronous=FULL``: the WAL is flushed to disk before the commit returns. That costs
about 1-6 ms per decision on the station's disks instead of 0.1 ms; a decision arrives
at human pace, so the flush is free in practice, while a full scan upserting a thousand
episodes would pay it a thousand times.

Threads. One connection per Store, shared by every thread and guarded by a re-entrant
lock held for each public call's whole transaction. The watcher's analysis threads and
the UI thread therefore take turns; each turn is a few small statements (milliseconds),
and short-lived worker threads need not open connections of their own. Other processes
(``dqaf-tui report`` beside a running ``watch``) are serialised by SQLite itself: every
write transaction is ``BEGIN IMMEDIATE`` and waits up to ``timeout_s`` for the lock.
One ``watch`` per state folder and claims on the episodes being assessed:
:mod:`dqaf_tui.store.locks` (``watch_lock`` of :meth:`Database.open`, :meth:`claim`).

Read-only. A state folder (or file) this process cannot write, e.g. an archived copy,
is opened read-only: every read works, and any write raises :class:`StoreError`
saying the store is read-only. Its layout is not upgraded (from :data:`READABLE_FROM`
on it need not be).

Damage. A file that is not an SQLite database, or whose pages are damaged ("database
disk image is malformed"), raises :class:`StoreError` naming the file and what to do,
at opening or at whichever later call meets the damage; never a raw sqlite3 error.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Self

from dqaf_tui.store.locks import EpisodeClaim, WatchLock
from dqaf_tui.store.rows import StoreError, UnknownEpisode, to_sql_time
from dqaf_tui.store.schema import STORE_VERSION, add_auxiliary, migrate, user_version

logger = logging.getLogger(__name__)

DB_NAME = "state.db"
STATE_DIR_NAME = ".dqaf"


def default_state_dir(recordings: Path | str) -> Path:
    """The state folder used when the user names none: ``<recordings>/.dqaf``."""
    return Path(recordings) / STATE_DIR_NAME


#: The oldest layout the read queries understand: a read-only store of this layout or
#: newer is read as it is (it cannot be upgraded).
READABLE_FROM = 2


def _utc_now() -> datetime:
    return datetime.now(UTC)


def damaged(path: Path, exc: sqlite3.DatabaseError) -> StoreError:
    """The error for a file SQLite finds damaged or foreign (module docstring)."""
    what = str(exc) or type(exc).__name__
    if "not a database" in what:
        return StoreError(f"{path}: not a usable state database ({what}: no dqaf-tui "
                          "store); name another --state-dir, or move this file aside")
    return StoreError(f"{path}: the state database is damaged ({what}); it holds the "
                      "operators' decisions: keep a copy, try `sqlite3 state.db .recover`, "
                      "or move it aside to start an empty one")


def _is_damage(exc: sqlite3.DatabaseError) -> bool:
    """SQLITE_CORRUPT / SQLITE_NOTADB: plain DatabaseError, not a subclass (busy, full
    disk and constraint errors are OperationalError / IntegrityError)."""
    return type(exc) is sqlite3.DatabaseError


def _writable(folder: Path, path: Path) -> bool:
    return os.access(folder, os.W_OK) and (not path.exists() or os.access(path, os.W_OK))


def _connect(target: str | Path, timeout_s: float, uri: bool = False) -> sqlite3.Connection:
    conn = sqlite3.connect(target, timeout=timeout_s, isolation_level=None,
                           check_same_thread=False, uri=uri)
    conn.row_factory = sqlite3.Row
    return conn


class Database:
    """One SQLite connection with the store's transaction, threading and durability
    rules (module docstring). Open it with :meth:`open`; use it as a context manager
    or call :meth:`close`."""

    def __init__(self, conn: sqlite3.Connection, path: Path,
                 clock: Callable[[], datetime], *, read_only: bool = False,
                 watch_lock: WatchLock | None = None) -> None:
        self._conn: sqlite3.Connection | None = conn
        self._lock = threading.RLock()
        self._clock = clock
        self.path = path
        """The database file."""
        self.read_only = read_only
        """Opened read-only (its folder or file is not writable): writes raise."""
        self._watch_lock = watch_lock

    @classmethod
    def open(cls, state_dir: Path | str, *, clock: Callable[[], datetime] | None = None,
             timeout_s: float = 10.0, watch_lock: bool = False) -> Self:
        """Open (creating the folder and the file if needed) ``state_dir/state.db`` and
        migrate it to the current layout; a folder or file that cannot be written is
        opened read-only (module docstring). ``clock`` returns the time stamped on rows
        (aware datetime; default now, UTC). ``watch_lock``: also take the folder's
        watcher lock, held until :meth:`close` (``dqaf_tui.store.locks``). Raises
        :class:`StoreError` if the file is not a usable database, is newer than this
        program, the folder cannot be made, or (``AlreadyWatched``) another watcher
        holds the folder."""
        folder = Path(state_dir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"{folder}: cannot create the state folder ({exc})") from exc
        path = folder / DB_NAME
        if not folder.is_dir():
            raise StoreError(f"{folder}: not a folder (a state folder holds {DB_NAME})")
        if not _writable(folder, path):
            if watch_lock:
                raise StoreError(f"{folder}: the state folder is read-only: watching needs "
                                 "to write it (name a writable --state-dir)")
            return cls._open_read_only(path, clock or _utc_now, timeout_s)
        lock = WatchLock.acquire(folder) if watch_lock else None
        try:
            conn = _connect(path, timeout_s)
        except sqlite3.Error as exc:
            if lock is not None:
                lock.release()
            raise StoreError(f"{path}: cannot be opened ({exc})") from exc
        try:
            mode = conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise StoreError(f"{path}: cannot use WAL journal mode (got {mode!r})")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.execute("PRAGMA foreign_keys=ON")
            migrate(conn)
            add_auxiliary(conn)
        except sqlite3.DatabaseError as exc:
            conn.close()
            if lock is not None:
                lock.release()
            if _is_damage(exc):
                raise damaged(path, exc) from exc
            raise StoreError(f"{path}: cannot be opened ({exc})") from exc
        except BaseException:
            conn.close()
            if lock is not None:
                lock.release()
            raise
        return cls(conn, path, clock or _utc_now, watch_lock=lock)

    @classmethod
    def _open_read_only(cls, path: Path, clock: Callable[[], datetime],
                        timeout_s: float) -> Self:
        """The store of a folder this process cannot write: read as it is. SQLite reads a
        WAL database read-only when its ``-shm`` file exists or can be made; else the
        file is read as immutable (the folder is not written by anyone meanwhile)."""
        if not path.is_file():
            raise StoreError(f"{path}: no state database here, and the folder is "
                             "read-only so none can be made")
        uri = path.absolute().as_uri()
        last: sqlite3.Error | None = None
        for query in ("?mode=ro", "?immutable=1"):
            conn: sqlite3.Connection | None = None
            try:
                conn = _connect(uri + query, timeout_s, uri=True)
                found = user_version(conn)
                conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
            except sqlite3.DatabaseError as exc:
                if conn is not None:
                    conn.close()
                if _is_damage(exc):
                    raise damaged(path, exc) from exc
                last = exc
                continue
            if not READABLE_FROM <= found <= STORE_VERSION:
                conn.close()
                raise StoreError(
                    f"{path}: the state database has layout version {found} and its folder "
                    f"is read-only; this program reads versions {READABLE_FROM} to "
                    f"{STORE_VERSION} without writing: copy the folder somewhere writable "
                    "to upgrade it")
            if query == "?immutable=1" and os.path.exists(f"{path}-wal"):
                logger.warning("%s: read-only and its write-ahead log cannot be read: the "
                               "latest changes may be missing", path)
            logger.info("%s: opened read-only", path)
            return cls(conn, path, clock, read_only=True)
        raise StoreError(f"{path}: cannot be read in a read-only folder ({last})")

    def _refuse_write(self) -> StoreError:
        return StoreError(f"{self.path}: the state database is read-only here (its folder "
                          "or file cannot be written): nothing can be recorded in it")

    def claim(self, key: str, wait_s: float = 0.0) -> EpisodeClaim | None:
        """Claim episode ``key`` before assessing it: a held claim (release it, or use it
        as a context manager, when the assessment is stored), or None if another
        process (or Store) still assesses it after ``wait_s`` seconds. A caller that
        waited should look again whether the episode still needs assessing. Raises
        :class:`StoreError` on a read-only store (``dqaf_tui.store.locks``)."""
        if self.read_only:
            raise self._refuse_write()
        return EpisodeClaim.take(self.path.parent, key, wait_s)

    def is_claimed(self, key: str) -> bool:
        """Whether some process (this one included) claims ``key`` now."""
        return EpisodeClaim.is_claimed(self.path.parent, key)

    def close(self) -> None:
        """Close the connection. Idempotent; any later call raises StoreError."""
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None
            if self._watch_lock is not None:
                self._watch_lock.release()
                self._watch_lock = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            if self._conn is None:
                raise StoreError(f"{self.path}: the store is closed")
            try:
                yield self._conn
            except sqlite3.DatabaseError as exc:
                if _is_damage(exc):
                    raise damaged(self.path, exc) from exc
                raise

    @contextmanager
    def _write(self, *, durable: bool = False) -> Iterator[sqlite3.Connection]:
        """One IMMEDIATE transaction, committed on success and rolled back on any
        exception. ``durable`` flushes the WAL to disk at commit. Raises
        :class:`StoreError` on a read-only store."""
        if self.read_only:
            raise self._refuse_write()
        with self._read() as conn:
            if durable:
                conn.execute("PRAGMA synchronous=FULL")
            try:
                conn.execute("BEGIN IMMEDIATE")
                try:
                    yield conn
                    conn.execute("COMMIT")
                except BaseException:
                    if conn.in_transaction:
                        conn.execute("ROLLBACK")
                    raise
            finally:
                if durable:
                    conn.execute("PRAGMA synchronous=NORMAL")

    def _now(self) -> str:
        return to_sql_time(self._clock())

    @staticmethod
    def _episode_id(conn: sqlite3.Connection, key: str) -> int:
        row = conn.execute("SELECT id FROM episodes WHERE key = ?", (key,)).fetchone()
        if row is None:
            raise UnknownEpisode(key)
        return int(row[0])
