"""The store on real SQLite files: every operation, the log's rules, migrations, threads."""

from __future__ import annotations

import sqlite3
import threading
from datetime import date, datetime, timedelta
from pathlib import Path

import pytest

from dqaf_tui.report import SCHEMA_VERSION as REPORT_SCHEMA
from dqaf_tui.store import (
    STORE_VERSION,
    EpisodeState,
    NothingToUndo,
    Store,
    StoreError,
    UnknownEpisode,
    default_state_dir,
    episode_key,
)
from dqaf_tui.store.schema import migrate


class Clock:
    """A settable clock, so that times on rows are known."""

    def __init__(self) -> None:
        self.now = datetime(2025, 3, 1, 12, 0).astimezone()

    def __call__(self) -> datetime:
        return self.now

    def tick(self, **delta: float) -> None:
        self.now += timedelta(**delta)


@pytest.fixture
def clock() -> Clock:
    return Clock()


@pytest.fixture
def store(tmp_path: Path, clock: Clock):
    with Store.open(tmp_path / "state", clock=clock) as opened:
        yield opened


def report(score: float = 7.5, verdict: str = "pass", major: int = 0) -> dict:
    return {"schema_version": REPORT_SCHEMA, "quality": {"score": score, "telemetry_score": 8.0},
            "verdict": verdict, "errors": {"major": major, "minor": 2},
            "episode": {"duration_s": 12.5, "frames": 375}, "metrics": {"ldlj": None}}


def add(store: Store, key: str, **kw) -> None:
    store.upsert_episode(key, f"/rec/{key}", kw.pop("fp", "fp1"), "unitree_json", **kw)


def raw(store: Store) -> sqlite3.Connection:
    return sqlite3.connect(store.path, isolation_level=None)


# ---- opening and layout -----------------------------------------------------------
def test_open_creates_the_folder_in_wal_mode_at_the_current_version(tmp_path: Path) -> None:
    recordings = tmp_path / "recordings"
    with Store.open(default_state_dir(recordings)) as store:
        assert store.path == recordings / ".dqaf" / "state.db"
    conn = sqlite3.connect(recordings / ".dqaf" / "state.db")
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("PRAGMA user_version").fetchone()[0] == STORE_VERSION == 2


def test_open_refuses_a_newer_or_foreign_file(tmp_path: Path) -> None:
    newer = tmp_path / "newer"
    Store.open(newer).close()
    sqlite3.connect(newer / "state.db").execute("PRAGMA user_version = 99")
    with pytest.raises(StoreError, match="newer"):
        Store.open(newer)
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "state.db").write_bytes(b"not a database at all" * 100)
    with pytest.raises(StoreError, match="not a usable"):
        Store.open(tmp_path / "junk")
    with pytest.raises(StoreError, match="cannot create"):
        Store.open(tmp_path / "junk" / "state.db" / "inside")


def test_a_closed_store_refuses_calls(store: Store) -> None:
    store.close()
    store.close()
    with pytest.raises(StoreError, match="closed"):
        store.episodes()


def test_a_v1_database_is_upgraded_and_its_reports_summarised(tmp_path: Path) -> None:
    (tmp_path / "old").mkdir()
    conn = sqlite3.connect(tmp_path / "old" / "state.db", isolation_level=None)
    assert migrate(conn, target=1) == 1
    t = "2025-01-01T00:00:00.000000+00:00"
    conn.execute("INSERT INTO episodes VALUES (1,'a','/r/a','fp','mcap',NULL,NULL,"
                 "'assessed','complete',NULL,?,?,NULL,NULL)", (t, t))
    conn.execute("INSERT INTO assessments VALUES (1,1,'fp',1,'0.0.1',?,?)",
                 (t, '{"schema_version":1,"quality":{"score":6.5},"verdict":"fail",'
                     '"errors":{"major":3,"minor":1}}'))
    conn.execute("INSERT INTO decisions VALUES (1,1,1,'accept','ana',NULL,NULL,?,NULL)", (t,))
    conn.close()
    with Store.open(tmp_path / "old") as store:
        latest = store.latest_assessment("a")
        assert latest is not None
        assert (latest.score, latest.verdict, latest.major, latest.minor) == (6.5, "fail", 3, 1)
        assert store.decisions("a")[0].feedback_shown is False
        with pytest.raises(sqlite3.IntegrityError, match="append-only"):
            raw(store).execute("DELETE FROM decisions")
    assert sqlite3.connect(tmp_path / "old" / "state.db").execute(
        "PRAGMA user_version").fetchone()[0] == 2


# ---- episodes --------------------------------------------------------------------
def test_episode_key_is_the_posix_path_under_the_root(tmp_path: Path) -> None:
    assert episode_key(tmp_path, tmp_path / "pick" / "episode_0001") == "pick/episode_0001"
    with pytest.raises(ValueError):
        episode_key(tmp_path / "a", tmp_path / "b")


def test_upsert_inserts_then_updates_keeping_what_is_not_given(store: Store,
                                                               clock: Clock) -> None:
    row = store.upsert_episode("t/e1", "/rec/t/e1", "fp1", "unitree_json", task="pick",
                               operator="ana", state="recording", frames=10)
    assert (row.state, row.task, row.frames, row.first_seen) == ("recording", "pick", 10,
                                                                 clock.now)
    clock.tick(seconds=5)
    again = store.upsert_episode("t/e1", "/rec/t/e1", "fp2", "unitree_json", duration_s=3.0)
    assert (again.fingerprint, again.state, again.task, again.operator) == (
        "fp2", "recording", "pick", "ana")
    assert (again.frames, again.duration_s) == (10, 3.0)
    assert again.first_seen == row.first_seen and again.updated == clock.now
    assert store.episode("t/e1") == again and store.episode("nope") is None
    assert store.upsert_episode("t/e1", "/x", "fp2", "mcap", state="complete").state == "complete"


def test_assessed_needs_an_assessment(store: Store) -> None:
    with pytest.raises(ValueError):
        add(store, "e", state="assessed")
    add(store, "e")
    with pytest.raises(StoreError, match="no assessment"):
        store.set_state("e", EpisodeState.ASSESSED)
    store.add_assessment("e", report(), "fp1")
    store.set_state("e", "recording")
    store.set_state("e", "assessed")          # back to it after a detour
    assert store.episode("e").state == "assessed"  # type: ignore[union-attr]


def test_set_state_stores_and_clears_the_reason(store: Store) -> None:
    add(store, "e")
    for clear in (lambda: store.set_state("e", "complete"),
                  lambda: add(store, "e", state=EpisodeState.COMPLETE)):
        store.set_state("e", "failed", reason="data.json does not parse")
        failed = store.episode("e")
        assert failed is not None and (failed.state, failed.failure_reason) == (
            "failed", "data.json does not parse")
        add(store, "e")                   # no state given: state and reason are kept
        assert store.episode("e") == failed
        clear()                           # a new state clears the reason
        row = store.episode("e")
        assert row is not None and (row.state, row.failure_reason) == ("complete", None)
    with pytest.raises(UnknownEpisode):
        store.set_state("missing", "complete")


def test_episodes_filters_combine(store: Store) -> None:
    add(store, "b", task="pick", operator="ana", state="complete")
    add(store, "a", task="pick", operator="bo", state="failed")
    add(store, "c", task="place", operator="ana", state="complete")
    keys = lambda **kw: [e.key for e in store.episodes(**kw)]  # noqa: E731
    assert keys() == ["a", "b", "c"]
    assert keys(task="pick") == ["a", "b"]
    assert keys(task="pick", operator="ana") == ["b"]
    assert keys(state="complete") == ["b", "c"]
    assert keys(state=["failed", EpisodeState.COMPLETE], operator="bo") == ["a"]


def test_resume_puts_interrupted_analyses_back_to_how_the_recording_ended(store: Store) -> None:
    for key, ended in (("c", "complete"), ("a", "aborted"), ("n", None), ("r", "complete")):
        add(store, key, state=ended)
        store.set_state(key, "analyzing")
    store.add_assessment("r", report(), "fp1")   # assessed earlier, then re-analysed
    store.set_state("r", "analyzing")
    add(store, "done", state="complete")
    store.add_assessment("done", report(), "fp1")
    assert store.resume() == ["a", "c", "n", "r"]
    states = {e.key: e.state for e in store.episodes()}
    assert states == {"a": "aborted", "c": "complete", "n": "complete", "r": "complete",
                      "done": "assessed"}
    assert store.resume() == []


# ---- assessments -----------------------------------------------------------------
def test_add_assessment_stores_the_report_and_marks_the_episode(store: Store) -> None:
    add(store, "e", state="aborted")
    store.set_state("e", "analyzing", reason="stale")
    sent = {**report(score=6.25, verdict="fail", major=1), "metrics": {"ldlj": float("nan")},
            "trace": [{"t": float("inf")}]}          # not JSON: stored as null
    aid = store.add_assessment("e", sent, "fp1", tool_version="9.9")
    row = store.latest_assessment("e")
    assert row is not None and row.id == aid
    assert row.report == {**report(6.25, "fail", 1), "trace": [{"t": None}]}
    assert (row.score, row.telemetry_score, row.verdict, row.major, row.minor) == (
        6.25, 8.0, "fail", 1, 2)
    assert (row.fingerprint, row.tool_version, row.schema_version) == ("fp1", "9.9", REPORT_SCHEMA)
    episode = store.episode("e")
    assert episode is not None
    assert (episode.state, episode.failure_reason, episode.duration_s, episode.frames) == (
        "assessed", None, 12.5, 375)


def test_add_assessment_refuses_bad_input_and_writes_nothing(store: Store) -> None:
    with pytest.raises(UnknownEpisode):
        store.add_assessment("ghost", report(), "fp1")
    add(store, "e", state="complete")
    with pytest.raises(ValueError, match="schema_version"):
        store.add_assessment("e", {"verdict": "pass"}, "fp1")
    assert store.assessment_history("e") == []
    assert raw(store).execute("SELECT COUNT(*) FROM assessments").fetchone()[0] == 0


def test_add_assessment_is_one_transaction(store: Store) -> None:
    add(store, "e", state="complete")
    # Make the second statement of the transaction (the state change) fail.
    raw(store).execute("""CREATE TRIGGER refuse BEFORE UPDATE OF state ON episodes
                          BEGIN SELECT RAISE(ABORT, 'refused'); END""")
    with pytest.raises(sqlite3.IntegrityError, match="refused"):
        store.add_assessment("e", report(), "fp1")
    assert store.latest_assessment("e") is None
    assert raw(store).execute("SELECT COUNT(*) FROM assessments").fetchone()[0] == 0


def test_reassessment_keeps_the_history(store: Store, clock: Clock) -> None:
    add(store, "e")
    first = store.add_assessment("e", report(score=5.0), "fp1")
    clock.tick(minutes=1)
    second = store.add_assessment("e", report(score=9.0), "fp2")
    history = store.assessment_history("e")
    assert [a.id for a in history] == [first, second]
    assert [a.score for a in history] == [5.0, 9.0]
    assert history[1].created - history[0].created == timedelta(minutes=1)
    latest = store.latest_assessment("e")
    assert latest is not None and latest.id == second and latest.report["quality"]["score"] == 9.0
    older = store.assessment(first)
    assert older is not None and older.fingerprint == "fp1"
    assert store.assessment(999) is None


def test_needs_analysis_follows_the_current_fingerprint_and_schema(store: Store) -> None:
    assert store.needs_analysis("ghost", "fp1")
    add(store, "e")
    assert store.needs_analysis("e", "fp1")
    store.add_assessment("e", report(), "fp1")
    assert not store.needs_analysis("e", "fp1")
    assert store.needs_analysis("e", "fp2")
    assert store.needs_analysis("e", "fp1", schema_version=REPORT_SCHEMA + 1)
    store.add_assessment("e", report(), "fp2")
    assert not store.needs_analysis("e", "fp2")
    assert store.needs_analysis("e", "fp1")   # only the current assessment counts


# ---- decisions -------------------------------------------------------------------
def test_the_decision_log_is_append_only(store: Store) -> None:
    add(store, "e")
    store.record_decision("e", "accept", "ana")
    conn = raw(store)
    with pytest.raises(sqlite3.IntegrityError, match="append-only"):
        conn.execute("UPDATE decisions SET action = 'redo'")
    with pytest.raises(sqlite3.IntegrityError, match="append-only"):
        conn.execute("DELETE FROM decisions")
    assert [d.action for d in store.decisions("e")] == ["accept"]


def test_undo_cancels_the_latest_decision_still_in_force(store: Store) -> None:
    add(store, "e")
    store.record_decision("e", "accept", "ana")
    store.record_decision("e", "undo", "ana")
    assert store.current_decision("e") is None
    with pytest.raises(NothingToUndo):
        store.record_decision("e", "undo", "ana")
    accept = store.record_decision("e", "accept", "ana")
    redo = store.record_decision("e", "redo", "ana", reason="hand slipped")
    undo = store.record_decision("e", "undo", "ana")
    current = store.current_decision("e")
    assert current is not None and (current.id, current.action) == (accept, "accept")
    log = store.decisions("e")
    assert [d.action for d in log] == ["accept", "undo", "accept", "redo", "undo"]
    assert log[-1].id == undo and log[-1].undoes == redo
    store.record_decision("e", "undo", "ana")
    assert store.current_decision("e") is None
    assert len(store.decisions("e")) == 6


def test_record_decision_defaults_and_checks(store: Store) -> None:
    add(store, "e", task="pick")
    add(store, "other")
    assert store.decisions("e") == [] and store.current_decision("e") is None
    early = store.record_decision("e", "redo", "ana")
    first = store.add_assessment("e", report(), "fp1")
    second = store.add_assessment("e", report(), "fp2")
    store.record_decision("e", "accept", "bo", task="override", assessment_id=first,
                          feedback_shown=True)
    latest = store.record_decision("e", "accept", "ana")
    store.record_decision("e", "undo", "ana")
    log = store.decisions("e")
    assert [d.assessment_id for d in log] == [None, first, second, second]
    assert [d.task for d in log] == ["pick", "override", "pick", "pick"]
    assert [d.feedback_shown for d in log] == [False, True, False, False]
    assert [d.id for d in log[:3]] == [early, early + 1, latest] and log[1].operator == "bo"
    other = store.add_assessment("other", report(), "fp1")
    with pytest.raises(StoreError, match="not an assessment"):
        store.record_decision("e", "accept", "ana", assessment_id=other)
    with pytest.raises(UnknownEpisode):
        store.record_decision("ghost", "accept", "ana")
    with pytest.raises(ValueError):
        store.record_decision("e", "maybe", "ana")
    with pytest.raises(ValueError):
        store.record_decision("e", "accept", "")
    assert len(store.decisions()) == 4 and store.decisions("other") == []


def test_decision_counts_count_the_decisions_in_force_per_local_day(store: Store,
                                                                     clock: Clock) -> None:
    day = clock.now.date()
    for key in "abcdef":
        add(store, key)
    clock.now = datetime(day.year, day.month, day.day, 0, 0, 1).astimezone()
    store.record_decision("a", "accept", "ana")
    store.record_decision("b", "redo", "bo")
    store.record_decision("c", "accept", "ana")
    store.record_decision("c", "undo", "ana")
    store.record_decision("d", "accept", "ana")
    store.record_decision("d", "redo", "ana")        # changed her mind: counts as a redo
    clock.tick(days=-1)
    store.record_decision("e", "accept", "ana")      # yesterday
    store.record_decision("f", "accept", "ana")
    clock.tick(days=1)
    store.record_decision("f", "undo", "ana")        # undone today: counts nowhere
    clock.now = datetime(day.year, day.month, day.day, 23, 59, 59).astimezone()
    store.record_decision("a", "accept", "bo")       # a counts once
    assert store.decision_counts(day) == {"accepted": 1, "redo": 2}
    assert store.decision_counts(day, operator="ana") == {"accepted": 0, "redo": 1}
    assert store.decision_counts(day - timedelta(days=1)) == {"accepted": 1, "redo": 0}
    assert store.decision_counts(date(2000, 1, 1)) == {"accepted": 0, "redo": 0}


# ---- persistence and threads ------------------------------------------------------
def test_reopening_shows_everything_again(tmp_path: Path) -> None:
    with Store.open(tmp_path) as store:
        add(store, "e", task="pick", operator="ana", state="complete")
        store.add_assessment("e", report(score=4.0), "fp1")
        store.add_assessment("e", report(score=8.0), "fp2")
        store.record_decision("e", "accept", "ana", feedback_shown=True)
        before = (store.episodes(), store.assessment_history("e"), store.decisions())
    with Store.open(tmp_path) as store:
        assert (store.episodes(), store.assessment_history("e"), store.decisions()) == before
        assert not store.needs_analysis("e", "fp2")
        current = store.current_decision("e")
        assert current is not None and current.action == "accept"


def test_concurrent_writers_from_threads(tmp_path: Path) -> None:
    per_thread, errors = 40, []
    shared = Store.open(tmp_path)
    second = Store.open(tmp_path)   # a second connection: SQLite's own locking
    add(shared, "common")
    start = threading.Barrier(4)

    def work(n: int) -> None:
        store = shared if n % 2 else second
        try:
            start.wait()
            for i in range(per_thread):
                key = f"t{n}/e{i}"
                add(store, key, state="complete")
                store.set_state(key, "analyzing")
                store.add_assessment(key, report(score=float(i)), "fp1")
                store.record_decision(key, "accept", f"op{n}")
                store.record_decision("common", "redo", f"op{n}")
        except Exception as exc:  # collected: an exception in a thread is not a failure
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(n,)) for n in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert len(shared.episodes(state="assessed")) == 4 * per_thread
    ids = [d.id for d in shared.decisions()]
    assert len(ids) == len(set(ids)) == 4 * per_thread * 2
    assert len(second.decisions("common")) == 4 * per_thread
    assert raw(shared).execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    shared.close()
    second.close()
