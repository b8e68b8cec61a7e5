"""The state database's layout and its migrations.

The layout version lives in ``PRAGMA user_version`` (0 = empty file). ``MIGRATIONS[i]``
takes a database from version ``i`` to ``i + 1``; :func:`migrate` applies the missing
ones in order, each in its own ``BEGIN IMMEDIATE`` transaction together with the new
``user_version``, so a crash mid-migration leaves the previous version intact. A
migration is never edited once released: change the layout by appending one.

The ``decisions`` table is append-only, enforced by triggers that abort any UPDATE or
DELETE: the log is the record of what operators decided, and the current decision of
an episode is derived from it (see :mod:`dqaf_tui.store.decisions`).
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable

from dqaf_tui.store.rows import StoreError

_STATES = "'discovered','recording','complete','aborted','analyzing','assessed','failed'"

_V1 = [
    f"""CREATE TABLE episodes (
        id INTEGER PRIMARY KEY,
        key TEXT NOT NULL UNIQUE,
        path TEXT NOT NULL,
        fingerprint TEXT NOT NULL,
        format TEXT NOT NULL,
        task TEXT,
        operator TEXT,
        state TEXT NOT NULL CHECK (state IN ({_STATES})),
        -- how the recording ended; resume() puts an interrupted analysis back to it
        ended_as TEXT CHECK (ended_as IN ('complete', 'aborted')),
        failure_reason TEXT,
        first_seen TEXT NOT NULL,
        updated TEXT NOT NULL,
        duration_s REAL,
        frames INTEGER
    )""",
    "CREATE INDEX episodes_state ON episodes(state)",
    """CREATE TABLE assessments (
        id INTEGER PRIMARY KEY,
        episode_id INTEGER NOT NULL REFERENCES episodes(id),
        fingerprint TEXT NOT NULL,
        schema_version INTEGER NOT NULL,
        tool_version TEXT NOT NULL,
        created TEXT NOT NULL,
        report TEXT NOT NULL CHECK (json_valid(report))
    )""",
    "CREATE INDEX assessments_episode ON assessments(episode_id, id)",
    """CREATE TABLE decisions (
        id INTEGER PRIMARY KEY,
        episode_id INTEGER NOT NULL REFERENCES episodes(id),
        assessment_id INTEGER REFERENCES assessments(id),
        action TEXT NOT NULL CHECK (action IN ('accept', 'redo', 'undo')),
        operator TEXT NOT NULL,
        task TEXT,
        reason TEXT,
        time TEXT NOT NULL,
        undoes INTEGER REFERENCES decisions(id),
        CHECK ((action = 'undo') = (undoes IS NOT NULL))
    )""",
    "CREATE INDEX decisions_episode ON decisions(episode_id, id)",
    "CREATE INDEX decisions_time ON decisions(time)",
    """CREATE TRIGGER decisions_no_update BEFORE UPDATE ON decisions
       BEGIN SELECT RAISE(ABORT, 'decisions are append-only: UPDATE refused'); END""",
    """CREATE TRIGGER decisions_no_delete BEFORE DELETE ON decisions
       BEGIN SELECT RAISE(ABORT, 'decisions are append-only: DELETE refused'); END""",
]

# Version 2: summary columns on assessments (filled from the reports already stored)
# and whether the operator saw the feedback before deciding.
_V2 = [
    "ALTER TABLE assessments ADD COLUMN score REAL",
    "ALTER TABLE assessments ADD COLUMN telemetry_score REAL",
    "ALTER TABLE assessments ADD COLUMN verdict TEXT",
    "ALTER TABLE assessments ADD COLUMN major INTEGER",
    "ALTER TABLE assessments ADD COLUMN minor INTEGER",
    """UPDATE assessments SET
        score = json_extract(report, '$.quality.score'),
        telemetry_score = json_extract(report, '$.quality.telemetry_score'),
        verdict = json_extract(report, '$.verdict'),
        major = json_extract(report, '$.errors.major'),
        minor = json_extract(report, '$.errors.minor')""",
    """ALTER TABLE decisions ADD COLUMN feedback_shown INTEGER NOT NULL DEFAULT 0
        CHECK (feedback_shown IN (0, 1))""",
]


def _statements(sql: list[str]) -> Callable[[sqlite3.Connection], None]:
    def apply(conn: sqlite3.Connection) -> None:
        for statement in sql:
            conn.execute(statement)

    return apply


Migration = Callable[[sqlite3.Connection], None]

MIGRATIONS: list[Migration] = [_statements(_V1), _statements(_V2)]
"""``MIGRATIONS[i]`` upgrades a database from version ``i`` to ``i + 1``."""

STORE_VERSION = len(MIGRATIONS)
"""The layout version this code reads and writes."""


# Indexes that speed up queries without changing what the layout holds: made when a
# writable store is opened (IF NOT EXISTS), in any layout version, and harmless to a
# program that does not know them. A later migration must not create them again.
AUXILIARY = [
    # re-linking a moved folder looks its content up (dqaf_tui.store.relink)
    "CREATE INDEX IF NOT EXISTS episodes_fingerprint ON episodes(fingerprint)",
]


def add_auxiliary(conn: sqlite3.Connection) -> None:
    """Create the :data:`AUXILIARY` indexes missing (a migrated, writable database)."""
    for statement in AUXILIARY:
        conn.execute(statement)


def user_version(conn: sqlite3.Connection) -> int:
    """The layout version recorded in the database file."""
    return int(conn.execute("PRAGMA user_version").fetchone()[0])


def _known_version(found: int) -> int:
    """``found`` if this program can bring it to its layout, else StoreError: a newer
    layout is never downgraded, and a negative one was never written by any version
    (the file was altered), so no migration can be trusted to apply to it."""
    if found > STORE_VERSION:
        raise StoreError(f"the state database has layout version {found}, newer than "
                         f"this program's {STORE_VERSION}: upgrade dqaf-tui to open it")
    if found < 0:
        raise StoreError(f"the state database has layout version {found}, which no "
                         f"dqaf-tui writes (0 to {STORE_VERSION}): the file was altered; "
                         "it is left untouched")
    return found


def migrate(conn: sqlite3.Connection, target: int = STORE_VERSION) -> int:
    """Bring the database to layout ``target``, one transaction per migration.

    ``conn`` must be in autocommit mode (``isolation_level=None``) and outside a
    transaction. Safe against another process migrating at the same time: the version
    is read again once the write lock is held. Raises :class:`StoreError` if the file
    is newer than this code (it is never downgraded) or its version is negative.
    Returns the version reached.
    """
    if not 0 <= target <= STORE_VERSION:
        raise ValueError(f"no layout version {target} (known: 0..{STORE_VERSION})")
    found = _known_version(user_version(conn))
    while found < target:
        conn.execute("BEGIN IMMEDIATE")
        try:
            found = _known_version(user_version(conn))
            if found < target:
                MIGRATIONS[found](conn)
                found += 1
                # PRAGMA takes no parameters; ``found`` is an int we computed.
                conn.execute(f"PRAGMA user_version = {found}")
            conn.execute("COMMIT")
        except BaseException:
            conn.execute("ROLLBACK")
            raise
    return found
