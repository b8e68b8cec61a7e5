"""The Store: episodes, their assessments and the operators' decisions in one SQLite file.

How it is opened, how writes are made durable and how threads share it is in
:mod:`dqaf_tui.store.connection`; the layout and its migrations in
:mod:`dqaf_tui.store.schema`; how the current decision is derived from the append-only
log in :mod:`dqaf_tui.store.decisions`.
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Collection
from datetime import date, datetime, time, timedelta
from pathlib import Path
from time import monotonic
from typing import TYPE_CHECKING, Any

from dqaf_tui import __version__
from dqaf_tui.episode import EpisodeState
from dqaf_tui.store import decisions as decision_log
from dqaf_tui.store.connection import Database
from dqaf_tui.store.relink import find_move, root_of, roots
from dqaf_tui.store.rows import (
    AssessmentRow,
    DecisionAction,
    DecisionRow,
    EpisodeRow,
    NothingToUndo,
    StoreError,
    UnknownEpisode,
    to_sql_time,
)

if TYPE_CHECKING:
    import sqlite3

_ASSESSMENTS = "SELECT a.*, e.key AS key FROM assessments a JOIN episodes e ON e.id = a.episode_id"
_DECISIONS = "SELECT d.*, e.key AS key FROM decisions d JOIN episodes e ON e.id = d.episode_id"
_ENDINGS = (EpisodeState.COMPLETE, EpisodeState.ABORTED)

logger = logging.getLogger(__name__)
#: How long the roots of the stored episodes are trusted before being read again.
_ROOTS_S = 30.0


def episode_key(root: Path | str, path: Path | str) -> str:
    """The store key of the episode at ``path``: its path relative to the recordings
    ``root``, with ``/`` separators. Raises ValueError if ``path`` is not under it."""
    return Path(path).absolute().relative_to(Path(root).absolute()).as_posix()


def _upsert_state(state: EpisodeState | str | None) -> EpisodeState | None:
    if state is None:
        return None
    state = EpisodeState(state)
    if state is EpisodeState.ASSESSED:
        raise ValueError("an episode becomes 'assessed' through add_assessment()")
    return state


def _number(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else None


def _count(value: Any) -> int | None:
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _finite(value: Any) -> Any:
    """``value`` with every NaN or infinite float, at any depth, replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _to_json(report: dict[str, Any]) -> str:
    """Compact standard JSON; the slower walk runs only for reports holding NaN/inf."""
    options: dict[str, Any] = {"ensure_ascii": False, "separators": (",", ":")}
    try:
        return json.dumps(report, allow_nan=False, **options)
    except ValueError:
        return json.dumps(_finite(report), allow_nan=False, **options)


def _section(report: dict[str, Any], name: str) -> dict[str, Any]:
    value = report.get(name)
    return value if isinstance(value, dict) else {}


class Store(Database):
    """The durable state of one recordings tree: ``Store.open(state_dir)`` opens
    ``state_dir/state.db`` (see :meth:`Database.open`)."""

    _known_roots: set[str] | None = None
    _roots_read: float = 0.0

    # ---- episodes ---------------------------------------------------------------

    def upsert_episode(self, key: str, path: Path | str, fingerprint: str, format: str,
                       task: str | None = None, operator: str | None = None,
                       state: EpisodeState | str | None = None, *,
                       duration_s: float | None = None,
                       frames: int | None = None) -> EpisodeRow:
        """Insert the episode ``key`` or update it, and return the stored row.

        ``path`` is stored absolute. A new episode gets ``state`` or ``discovered``;
        for a known one, ``state=None`` keeps its state (and failure reason), and
        ``task``, ``operator``, ``duration_s``, ``frames`` given as None keep their
        stored values. ``first_seen`` is set once. ``state`` may not be ``assessed``
        (see :meth:`add_assessment`). An unknown ``key`` holding a moved episode's
        content takes over its row first (see :meth:`episode`)."""
        if not key:
            raise ValueError("an episode key cannot be empty")
        new_state = _upsert_state(state)
        self.episode(key, path=path, fingerprint=fingerprint)  # re-links a moved episode
        params = {
            "key": key, "path": str(Path(path).absolute()), "fp": fingerprint,
            "format": format, "task": task, "operator": operator,
            "state": None if new_state is None else new_state.value,
            "ended": new_state.value if new_state in _ENDINGS else None,
            "now": self._now(), "duration": duration_s, "frames": frames,
        }
        with self._write() as conn:
            row = conn.execute(
                """INSERT INTO episodes (key, path, fingerprint, format, task, operator,
                       state, ended_as, first_seen, updated, duration_s, frames)
                   VALUES (:key, :path, :fp, :format, :task, :operator,
                       COALESCE(:state, 'discovered'), :ended, :now, :now, :duration, :frames)
                   ON CONFLICT (key) DO UPDATE SET
                       path = excluded.path, fingerprint = excluded.fingerprint,
                       format = excluded.format,
                       task = COALESCE(excluded.task, task),
                       operator = COALESCE(excluded.operator, operator),
                       state = COALESCE(:state, state),
                       failure_reason = CASE WHEN :state IS NULL THEN failure_reason END,
                       ended_as = COALESCE(:ended, ended_as),
                       updated = excluded.updated,
                       duration_s = COALESCE(excluded.duration_s, duration_s),
                       frames = COALESCE(excluded.frames, frames)
                   RETURNING *""", params).fetchone()
        root = root_of(key, str(params["path"]))
        if root is not None and self._known_roots is not None:
            self._known_roots.add(root)
        return EpisodeRow.from_sql(row)

    def set_state(self, key: str, state: EpisodeState | str, reason: str | None = None) -> None:
        """Move episode ``key`` to ``state`` and store ``reason`` (why it failed or was
        aborted; None clears the previous one). ``assessed`` is allowed only for an
        episode that has an assessment (back to it after a detour), else StoreError;
        new assessments go through :meth:`add_assessment`. Raises :class:`UnknownEpisode`.
        """
        new_state = EpisodeState(state)
        ended = new_state.value if new_state in _ENDINGS else None
        with self._write() as conn:
            episode_id = self._episode_id(conn, key)
            if new_state is EpisodeState.ASSESSED and conn.execute(
                    "SELECT 1 FROM assessments WHERE episode_id = ?", (episode_id,)
            ).fetchone() is None:
                raise StoreError(f"episode {key!r} has no assessment: it cannot be 'assessed'")
            conn.execute(
                """UPDATE episodes SET state = ?, failure_reason = ?,
                       ended_as = COALESCE(?, ended_as), updated = ? WHERE id = ?""",
                (new_state.value, reason, ended, self._now(), episode_id))

    def episode(self, key: str, *, path: Path | str | None = None,
                fingerprint: str | None = None) -> EpisodeRow | None:
        """The episode ``key``, or None if the store has never seen it.

        An unknown ``key`` whose folder holds the content of a stored episode whose
        folder is gone is that episode, moved: its row is re-linked to ``key`` (new key
        and path; assessments and decisions kept) and returned
        (:mod:`dqaf_tui.store.relink`). ``path`` and ``fingerprint`` say where the
        episode of ``key`` is and its content, when the caller knows them."""
        with self._read() as conn:
            row = conn.execute("SELECT * FROM episodes WHERE key = ?", (key,)).fetchone()
            if row is None and not self.read_only:
                return self._relink(conn, key, path, fingerprint)
        return None if row is None else EpisodeRow.from_sql(row)

    def _roots(self, conn: sqlite3.Connection) -> set[str]:
        """The roots re-linking looks under: read once, kept up to date with this
        Store's writes, and read again after :data:`_ROOTS_S` (other processes')."""
        now = monotonic()
        if self._known_roots is None or now - self._roots_read > _ROOTS_S:
            self._known_roots, self._roots_read = roots(conn), now
        return self._known_roots

    def _relink(self, conn: sqlite3.Connection, key: str, path: Path | str | None,
                fp: str | None) -> EpisodeRow | None:
        move = find_move(conn, self._roots(conn), key, path, fp)
        if move is None:
            return None
        with self._write() as conn:  # re-checked: another process may have moved it
            row = conn.execute(
                """UPDATE episodes SET key = :key, path = :path, updated = :now
                   WHERE id = :id AND key = :old
                     AND NOT EXISTS (SELECT 1 FROM episodes WHERE key = :key)
                   RETURNING *""",
                {"key": move.key, "path": move.path, "now": self._now(), "id": move.id,
                 "old": move.old_key}).fetchone()
        if row is None:
            return None
        logger.info("episode %r moved to %r (same content): its assessments and decisions "
                    "follow it", move.old_key, move.key)
        return EpisodeRow.from_sql(row)

    def episodes(self, *, task: str | None = None, operator: str | None = None,
                 state: EpisodeState | str | Collection[EpisodeState | str] | None = None,
                 ) -> list[EpisodeRow]:
        """Every episode matching all the filters given (None = any), by key."""
        clauses: list[str] = []
        params: list[Any] = []
        if task is not None:
            clauses.append("task = ?")
            params.append(task)
        if operator is not None:
            clauses.append("operator = ?")
            params.append(operator)
        if state is not None:
            states = [state] if isinstance(state, str) else list(state)
            clauses.append(f"state IN ({', '.join('?' * len(states))})")
            params.extend(EpisodeState(s).value for s in states)
        where = f" WHERE {' AND '.join(clauses)}" if clauses else ""
        with self._read() as conn:
            rows = conn.execute(f"SELECT * FROM episodes{where} ORDER BY key", params)
            return [EpisodeRow.from_sql(row) for row in rows]

    def resume(self) -> list[str]:
        """Put every episode left ``analyzing`` (the program died mid-analysis) back to
        how its recording ended (``complete`` or ``aborted``; ``complete`` if never
        said), so it is analysed again. Returns their keys, sorted."""
        with self._write() as conn:
            keys = [row[0] for row in conn.execute(
                "SELECT key FROM episodes WHERE state = 'analyzing' ORDER BY key")]
            conn.execute(
                """UPDATE episodes SET state = COALESCE(ended_as, 'complete'), updated = ?
                   WHERE state = 'analyzing'""", (self._now(),))
        return keys

    # ---- assessments ------------------------------------------------------------

    def add_assessment(self, key: str, report: dict[str, Any], fingerprint: str, *,
                       tool_version: str = __version__) -> int:
        """Store ``report`` (a JSON-serialisable dict, e.g. ``Assessment.model_dump(
        mode="json")``) as the newest assessment of ``key``, computed from content
        ``fingerprint``, and mark the episode ``assessed``: both in ONE transaction, so
        either both happen or neither. Earlier assessments stay as history. The
        report's ``episode.duration_s``/``frames`` update the episode when present.
        NaN and infinities are stored as ``null``, as ``model_dump_json`` writes them
        (``model_dump(mode="json")`` keeps them, and they are not JSON). Returns the
        assessment id. Raises :class:`UnknownEpisode`; ValueError if the report lacks
        an integer ``schema_version``."""
        version = report.get("schema_version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise ValueError("the report has no integer 'schema_version'")
        text = _to_json(report)
        quality, errors, info = (_section(report, name)
                                 for name in ("quality", "errors", "episode"))
        verdict = report.get("verdict")
        with self._write() as conn:
            episode_id = self._episode_id(conn, key)
            now = self._now()
            cursor = conn.execute(
                """INSERT INTO assessments (episode_id, fingerprint, schema_version,
                       tool_version, created, report, score, telemetry_score, verdict,
                       major, minor) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)""",
                (episode_id, fingerprint, version, tool_version, now, text,
                 _number(quality.get("score")), _number(quality.get("telemetry_score")),
                 verdict if isinstance(verdict, str) else None,
                 _count(errors.get("major")), _count(errors.get("minor"))))
            conn.execute(
                """UPDATE episodes SET state = 'assessed', failure_reason = NULL,
                       updated = ?, duration_s = COALESCE(?, duration_s),
                       frames = COALESCE(?, frames) WHERE id = ?""",
                (now, _number(info.get("duration_s")), _count(info.get("frames")),
                 episode_id))
            assessment_id = cursor.lastrowid
        assert assessment_id is not None
        return assessment_id

    def assessment(self, assessment_id: int) -> AssessmentRow | None:
        """The assessment with this id, or None."""
        with self._read() as conn:
            row = conn.execute(f"{_ASSESSMENTS} WHERE a.id = ?", (assessment_id,)).fetchone()
        return None if row is None else AssessmentRow.from_sql(row)

    def latest_assessment(self, key: str) -> AssessmentRow | None:
        """The current (newest) assessment of ``key``, or None if never assessed."""
        with self._read() as conn:
            row = conn.execute(f"{_ASSESSMENTS} WHERE e.key = ? ORDER BY a.id DESC LIMIT 1",
                               (key,)).fetchone()
        return None if row is None else AssessmentRow.from_sql(row)

    def assessment_history(self, key: str) -> list[AssessmentRow]:
        """Every assessment of ``key``, oldest first (the last one is current)."""
        with self._read() as conn:
            rows = conn.execute(f"{_ASSESSMENTS} WHERE e.key = ? ORDER BY a.id", (key,))
            return [AssessmentRow.from_sql(row) for row in rows]

    def needs_analysis(self, key: str, fingerprint: str,
                       schema_version: int | None = None) -> bool:
        """False only if the current assessment of ``key`` was computed from exactly
        ``fingerprint`` with report layout ``schema_version`` (default: the report
        model's ``SCHEMA_VERSION``); True otherwise, also for unknown episodes."""
        if schema_version is None:
            # Imported here: the report model pulls in pydantic, which plain store
            # users (scripts, the crash test's child) do not need.
            from dqaf_tui.report import SCHEMA_VERSION

            schema_version = SCHEMA_VERSION
        with self._read() as conn:
            row = conn.execute(
                """SELECT a.fingerprint, a.schema_version FROM assessments a
                   JOIN episodes e ON e.id = a.episode_id
                   WHERE e.key = ? ORDER BY a.id DESC LIMIT 1""", (key,)).fetchone()
        return row is None or row[0] != fingerprint or row[1] != schema_version

    # ---- decisions --------------------------------------------------------------

    def record_decision(self, key: str, action: DecisionAction | str, operator: str,
                        task: str | None = None, reason: str | None = None,
                        assessment_id: int | None = None,
                        feedback_shown: bool = False) -> int:
        """Append a decision to the log, flushed to disk before returning; returns its id.

        ``accept``/``redo`` refer to ``assessment_id`` (default: the episode's current
        assessment, or none). ``undo`` cancels the latest decision of ``key`` not yet
        undone, and by default refers to that decision's assessment; it raises
        :class:`NothingToUndo` (and writes nothing) when there is none. ``task``
        defaults to the episode's task. Raises :class:`UnknownEpisode`, and
        :class:`StoreError` if ``assessment_id`` is not an assessment of ``key``."""
        action = DecisionAction(action)
        if not operator:
            raise ValueError("a decision needs an operator")
        with self._write(durable=True) as conn:
            row = conn.execute("SELECT id, task FROM episodes WHERE key = ?", (key,)).fetchone()
            if row is None:
                raise UnknownEpisode(key)
            episode_id, episode_task = int(row[0]), row[1]
            undoes: int | None = None
            if action is DecisionAction.UNDO:
                log = conn.execute(f"{_DECISIONS} WHERE d.episode_id = ? ORDER BY d.id",
                                   (episode_id,))
                cancelled = decision_log.current(DecisionRow.from_sql(r) for r in log)
                if cancelled is None:
                    raise NothingToUndo(key)
                undoes = cancelled.id
                if assessment_id is None:
                    assessment_id = cancelled.assessment_id
            elif assessment_id is None:
                latest = conn.execute(
                    "SELECT MAX(id) FROM assessments WHERE episode_id = ?", (episode_id,)
                ).fetchone()[0]
                assessment_id = None if latest is None else int(latest)
            if assessment_id is not None and conn.execute(
                    "SELECT 1 FROM assessments WHERE id = ? AND episode_id = ?",
                    (assessment_id, episode_id)).fetchone() is None:
                raise StoreError(f"assessment {assessment_id} is not an assessment of {key!r}")
            cursor = conn.execute(
                """INSERT INTO decisions (episode_id, assessment_id, action, operator, task,
                       reason, time, feedback_shown, undoes)
                   VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)""",
                (episode_id, assessment_id, action.value, operator,
                 episode_task if task is None else task, reason, self._now(),
                 int(bool(feedback_shown)), undoes))
            decision_id = cursor.lastrowid
        assert decision_id is not None
        return decision_id

    def decisions(self, key: str | None = None) -> list[DecisionRow]:
        """The decision log (of ``key``, or of every episode), in the order written."""
        where, params = ("WHERE e.key = ?", (key,)) if key is not None else ("", ())
        with self._read() as conn:
            rows = conn.execute(f"{_DECISIONS} {where} ORDER BY d.id", params)
            return [DecisionRow.from_sql(row) for row in rows]

    def last_operator(self) -> str | None:
        """The operator of the latest decision written (an undo too), None before any:
        who was at the station last, offered as the name at the next start."""
        with self._read() as conn:
            row = conn.execute("SELECT operator FROM decisions ORDER BY id DESC LIMIT 1"
                               ).fetchone()
        return row[0] if row is not None else None

    def current_decision(self, key: str) -> DecisionRow | None:
        """The decision in force for ``key`` (the log folded, see
        :mod:`dqaf_tui.store.decisions`), or None if undecided."""
        return decision_log.current(self.decisions(key))

    def decision_counts(self, day: date, operator: str | None = None) -> dict[str, int]:
        """``{"accepted": n, "redo": m}``: episodes whose decision in force is an accept
        (a redo) made on ``day``, a local calendar day, by ``operator`` if given. An
        undone decision no longer counts; an episode counts once."""
        start = to_sql_time(datetime.combine(day, time.min))
        end = to_sql_time(datetime.combine(day + timedelta(days=1), time.min))
        with self._read() as conn:
            rows = conn.execute(
                f"""{_DECISIONS} WHERE d.episode_id IN (SELECT episode_id FROM decisions
                        WHERE time >= ? AND time < ?) ORDER BY d.id""", (start, end))
            log = [DecisionRow.from_sql(row) for row in rows]
        counts = {"accepted": 0, "redo": 0}
        for entry in decision_log.current_by_episode(log).values():
            made = to_sql_time(entry.time)
            if start <= made < end and operator in (None, entry.operator):
                counts["accepted" if entry.action is DecisionAction.ACCEPT else "redo"] += 1
        return counts
