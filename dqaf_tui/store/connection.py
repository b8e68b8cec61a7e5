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
"""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Self

from dqaf_tui.store.rows import StoreError, UnknownEpisode, to_sql_time
from dqaf_tui.store.schema import migrate

DB_NAME = "state.db"
STATE_DIR_NAME = ".dqaf"


def default_state_dir(recordings: Path | str) -> Path:
    """The state folder used when the user names none: ``<recordings>/.dqaf``."""
    return Path(recordings) / STATE_DIR_NAME


def _utc_now() -> datetime:
    return datetime.now(UTC)


class Database:
    """One SQLite connection with the store's transaction, threading and durability
    rules (module docstring). Open it with :meth:`open`; use it as a context manager
    or call :meth:`close`."""

    def __init__(self, conn: sqlite3.Connection, path: Path,
                 clock: Callable[[], datetime]) -> None:
        self._conn: sqlite3.Connection | None = conn
        self._lock = threading.RLock()
        self._clock = clock
        self.path = path
        """The database file."""

    @classmethod
    def open(cls, state_dir: Path | str, *, clock: Callable[[], datetime] | None = None,
             timeout_s: float = 10.0) -> Self:
        """Open (creating the folder and the file if needed) ``state_dir/state.db`` and
        migrate it to the current layout. ``clock`` returns the time stamped on rows
        (aware datetime; default now, UTC). Raises :class:`StoreError` if the file is
        not a usable database, is newer than this program, or the folder cannot be made."""
        folder = Path(state_dir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"{folder}: cannot create the state folder ({exc})") from exc
        path = folder / DB_NAME
        conn = sqlite3.connect(path, timeout=timeout_s, isolation_level=None,
                               check_same_thread=False)
        conn.row_factory = sqlite3.Row
        try:
            mode = conn.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if str(mode).lower() != "wal":
                raise StoreError(f"{path}: cannot use WAL journal mode (got {mode!r})")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.execute("PRAGMA foreign_keys=ON")
            migrate(conn)
        except sqlite3.DatabaseError as exc:
            conn.close()
            raise StoreError(f"{path}: not a usable state database ({exc})") from exc
        except BaseException:
            conn.close()
            raise
        return cls(conn, path, clock or _utc_now)

    def close(self) -> None:
        """Close the connection. Idempotent; any later call raises StoreError."""
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None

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
            yield self._conn

    @contextmanager
    def _write(self, *, durable: bool = False) -> Iterator[sqlite3.Connection]:
        """One IMMEDIATE transaction, committed on success and rolled back on any
        exception. ``durable`` flushes the WAL to disk at commit."""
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
