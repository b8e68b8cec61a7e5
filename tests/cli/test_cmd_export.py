"""Manifests: filters, order with ties, decision provenance, byte-identical reruns, CSV and
JSONL through the CLI."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from analytics_fixtures import Clock, known_store, minimal_report, simulated_task

from dqaf_tui.analytics.manifest import COLUMNS, Filter, manifest_rows, to_csv
from dqaf_tui.analytics.records import load_records
from dqaf_tui.cli import main
from dqaf_tui.store import Store


@pytest.fixture
def store(tmp_path: Path):
    with known_store(tmp_path / "state", Clock()) as opened:
        yield opened


def keys(store: Store, **kw) -> list[str]:
    return [r["key"] for r in manifest_rows(load_records(store), Filter(**kw))]


def test_order_is_score_then_key(store: Store) -> None:
    # scores: expert 10, 0002 9, 0001 8, hand/0003 7 and pick/0003 7 (tie: by key), 0004 6.5,
    # hand/0002 6, 0005 5, hand/0001 4; 0006 has no assessment
    assert keys(store) == ["pick/experts/episode_0001", "pick/episode_0002", "pick/episode_0001",
                           "hand/episode_0003", "pick/episode_0003", "pick/episode_0004",
                           "hand/episode_0002", "pick/episode_0005", "hand/episode_0001"]


def test_filters(store: Store) -> None:
    # current decision accept: 0002 (redo then accept), 0001, 0004, expert; 0005 was undone
    assert keys(store, accepted=True) == ["pick/experts/episode_0001", "pick/episode_0002",
                                          "pick/episode_0001", "pick/episode_0004"]
    assert keys(store, accepted=True, experts=False)[0] == "pick/episode_0002"
    assert keys(store, min_score=7.0) == keys(store)[:5]
    assert keys(store, verdict="fail") == ["pick/episode_0003", "pick/episode_0005",
                                           "hand/episode_0001"]
    assert keys(store, task="handover") == ["hand/episode_0003", "hand/episode_0002",
                                            "hand/episode_0001"]
    assert keys(store, operator="bob") == ["hand/episode_0003"]   # from the report
    assert keys(store, operator="unknown") == []                   # no such operator
    assert keys(store, task="pick", min_score=6.6, verdict="pass", experts=False) == [
        "pick/episode_0002", "pick/episode_0001"]


def test_row_provenance(store: Store) -> None:
    rows = {r["key"]: r for r in manifest_rows(load_records(store), Filter())}
    r = rows["pick/episode_0002"]
    assert list(r) == list(COLUMNS)
    assert (r["decision"], r["decided_by"], r["feedback_shown"]) == ("accept", "station", True)
    assert r["decision_assessment_id"] == r["assessment_id"] and r["decision_stale"] is False
    assert r["decided_at"].startswith("2025-03-01T")
    assert (r["score"], r["telemetry_score"], r["major"], r["duration_s"]) == (9.0, 8.5, 0, 42.0)
    assert rows["hand/episode_0001"]["decision"] is None
    assert rows["hand/episode_0001"]["operator"] is None       # none recorded: null
    # a newer assessment after the decision: the accept now refers to an older one
    store.add_assessment("pick/episode_0002", minimal_report(3.0, 5, "fail", 42.0),
                         "fp1:pick/episode_0002")
    r = {r["key"]: r for r in manifest_rows(load_records(store), Filter())}["pick/episode_0002"]
    assert r["decision_stale"] is True and r["decision_assessment_id"] < r["assessment_id"]


def test_csv_cells(store: Store) -> None:
    rows = manifest_rows(load_records(store), Filter(task="handover"))
    parsed = list(csv.DictReader(io.StringIO(to_csv(rows).decode())))
    assert [p["key"] for p in parsed] == [r["key"] for r in rows]
    assert parsed[0]["score"] == "7.0" and parsed[0]["operator"] == "bob"
    assert parsed[1]["operator"] == "" and parsed[1]["decision_stale"] == ""


@pytest.fixture(scope="module")
def task_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulated_task(tmp_path_factory.mktemp("sim") / "pick", seed=9)


def export(task_dir: Path, state: Path, capsysbinary, *extra: str) -> bytes:
    assert main(["export", str(task_dir), "--state-dir", str(state), "--no-vlm", *extra]) == 0
    return capsysbinary.readouterr().out


def test_cli_reruns_are_byte_identical(task_dir: Path, tmp_path: Path, capsysbinary) -> None:
    state = tmp_path / "state"
    first = export(task_dir, state, capsysbinary)
    rows = [json.loads(line) for line in first.decode().splitlines()]
    assert len(rows) == 11
    scores = [r["score"] for r in rows]
    assert scores == sorted(scores, reverse=True)
    assert export(task_dir, state, capsysbinary) == first
    out = tmp_path / "m.jsonl"
    assert export(task_dir, state, capsysbinary, "--out", str(out)) == b""
    assert out.read_bytes() == first
    as_csv = export(task_dir, state, capsysbinary, "--format", "csv")
    assert export(task_dir, state, capsysbinary, "--format", "csv") == as_csv
    parsed = list(csv.DictReader(io.StringIO(as_csv.decode())))
    assert [p["key"] for p in parsed] == [r["key"] for r in rows]
    assert [p["score"] for p in parsed] == [repr(r["score"]) for r in rows]


def test_cli_filters(task_dir: Path, tmp_path: Path, capsysbinary) -> None:
    state = tmp_path / "state"
    every = [json.loads(x) for x in export(task_dir, state, capsysbinary).splitlines()]

    def listed(*extra: str) -> list[str]:
        return [json.loads(x)["key"] for x in export(task_dir, state, capsysbinary, *extra)
                .splitlines()]

    assert listed("--exclude-experts") == [r["key"] for r in every if "experts" not in r["key"]]
    assert listed("--verdict", "pass") == [r["key"] for r in every if r["verdict"] == "pass"]
    q = every[4]["score"]
    assert listed("--min-score", str(q)) == [r["key"] for r in every if r["score"] >= q]
    assert listed("--task", "pick_can") == [r["key"] for r in every]
    assert listed("--task", "other_task") == []
    assert listed("--task", str(task_dir / "task.toml")) == [r["key"] for r in every]
    assert listed("--accepted") == []
    with Store.open(state) as store:
        store.record_decision("episode_0004", "accept", operator="ana", feedback_shown=True)
        store.record_decision("episode_0002", "redo", operator="ana")
    assert listed("--accepted") == ["episode_0004"]
    (row,) = [json.loads(x) for x in export(task_dir, state, capsysbinary, "--accepted")
              .splitlines()]
    assert (row["decided_by"], row["feedback_shown"], row["decision_stale"]) == \
        ("ana", True, False)
