"""The study table on a store of known values: every number against a hand calculation."""

from __future__ import annotations

from pathlib import Path

import pytest
from analytics_fixtures import Clock, known_store

from dqaf_tui.analytics.records import condition_of, is_expert, load_records
from dqaf_tui.analytics.table import build_table, mean_sem


@pytest.fixture
def records(tmp_path: Path):
    with known_store(tmp_path / "state", Clock()) as store:
        yield load_records(store)


def rows_by_group(rows):
    return {(r.operator, r.task, r.condition): r for r in rows}


def test_mean_sem_by_hand() -> None:
    # mean 5; squared deviations sum 32; s = sqrt(32 / 7); SEM = s / sqrt(8)
    m = mean_sem([2, 4, 4, 4, 5, 5, 7, 9])
    assert m.mean == pytest.approx(5.0)
    assert m.sem == pytest.approx(0.7559289460)
    assert m.n == 8
    one = mean_sem([3.5])
    assert (one.mean, one.sem, one.n) == (3.5, None, 1)
    assert "n=1" in one.text()
    assert mean_sem([]).mean is None


def test_groups_and_order(records) -> None:
    rows = build_table(records)
    assert [(r.operator, r.task, r.condition, r.n) for r in rows] == [
        ("ana", "pick", "feedback", 3),       # 0001, 0002, 0003 (expert and 0006 left out)
        ("ana", "pick", "no_feedback", 1),    # 0004
        ("ana", "pick", "unknown", 1),        # 0005: its accept was undone
        ("bob", "handover", "unknown", 1),    # operator only in the report
        ("unknown", "handover", "unknown", 2),
    ]


def test_feedback_group_numbers(records) -> None:
    row = rows_by_group(build_table(records))[("ana", "pick", "feedback")]
    # durations 42, 40, 47: mean 43, deviations -1 -3 4, s^2 = 26 / 2 = 13
    assert row.completion_time.mean == pytest.approx(43.0)
    assert row.completion_time.sem == pytest.approx((13 / 3) ** 0.5)      # 2.0817
    # scores 9, 8, 7: mean 8, s^2 = 1
    assert row.score.mean == pytest.approx(8.0)
    assert row.score.sem == pytest.approx(0.5773502692)
    # major 0, 1, 4: mean 5/3, squared deviations 25/9 + 4/9 + 49/9 = 78/9, s^2 = 39/9
    assert row.major.mean == pytest.approx(5 / 3)
    assert row.major.sem == pytest.approx(1.2018504251)
    assert row.n_pass == 2
    assert row.success_rate == pytest.approx(200 / 3)
    assert set(row.keys) == {"pick/episode_0001", "pick/episode_0002", "pick/episode_0003"}


def test_single_episode_groups_have_no_sem(records) -> None:
    groups = rows_by_group(build_table(records))
    nofb = groups[("ana", "pick", "no_feedback")]
    assert (nofb.completion_time.mean, nofb.score.mean, nofb.major.mean) == (50.0, 6.5, 2.0)
    assert nofb.completion_time.sem is None and nofb.score.sem is None
    assert nofb.success_rate == 100.0
    # major 3 would pass "three or less", but the stored verdict (plan incomplete) is fail
    assert groups[("ana", "pick", "unknown")].success_rate == 0.0
    d = nofb.as_dict()
    assert d["score"] == {"mean": 6.5, "sem": None, "n": 1}


def test_unknown_operator_group(records) -> None:
    row = rows_by_group(build_table(records))[("unknown", "handover", "unknown")]
    # durations 60, 70 -> s = 7.0711, SEM = 5; scores 4, 6 -> SEM 1; major 5, 1 -> SEM 2
    assert (row.completion_time.mean, row.completion_time.sem) == pytest.approx((65.0, 5.0))
    assert (row.score.mean, row.score.sem) == pytest.approx((5.0, 1.0))
    assert (row.major.mean, row.major.sem) == pytest.approx((3.0, 2.0))
    assert row.success_rate == 50.0


def test_experts_included_on_request(records) -> None:
    row = rows_by_group(build_table(records, include_experts=True))[("ana", "pick", "feedback")]
    # durations 42, 40, 47, 35: mean 41, squared deviations 1 + 1 + 36 + 36 = 74, s^2 = 74/3
    assert row.n == 4
    assert row.completion_time.mean == pytest.approx(41.0)
    assert row.completion_time.sem == pytest.approx((74 / 3) ** 0.5 / 2)   # 2.4833
    assert row.success_rate == 75.0


def test_conditions_and_experts(records) -> None:
    by_key = {r.key: r for r in records}
    assert by_key["pick/episode_0002"].condition == "feedback"   # redo(no fb), then accept(fb)
    assert by_key["pick/episode_0004"].condition == "no_feedback"
    assert by_key["pick/episode_0005"].condition == "unknown"    # accept undone
    assert by_key["pick/episode_0006"].assessment is None
    assert condition_of(None) == "unknown"
    assert is_expert("pick/experts/episode_0001")
    assert not is_expert("pick/episode_0001") and not is_expert("experts_old/episode_1")
