"""Segmentation, per-segment statuses and the R3 rule, against hand-worked cases."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest

from dqaf_tui.analysis.segments import runs, segment_windows, statuses


def test_windows_cover_every_sample_once_and_merge_a_short_tail() -> None:
    t = np.arange(0, 12.3, 1 / 30)  # 12.3 s: tail of 2.3 s >= 1.25 s stays a segment
    w = segment_windows(t, 30.0, 2.5)
    assert [x.index for x in w] == [0, 1, 2, 3, 4]
    assert w[0].start == 0 and w[-1].stop == len(t)
    assert all(a.stop == b.start for a, b in pairwise(w))
    assert w[1].t_start == pytest.approx(2.5) and w[1].start == 75
    t2 = np.arange(0, 11.0, 1 / 30)  # tail of 1.0 s < 1.25 s merges into the 4th
    w2 = segment_windows(t2, 30.0, 2.5)
    assert len(w2) == 4 and w2[-1].t_start == pytest.approx(7.5)
    assert w2[-1].t_end == pytest.approx(t2[-1] + 1 / 30)


def test_short_episode_is_one_segment_and_empty_is_none() -> None:
    t = np.arange(0, 1.0, 1 / 30)
    assert len(segment_windows(t, 30.0, 2.5)) == 1
    assert segment_windows(np.zeros(0), 30.0) == []


def test_status_exceed_near_ok_with_nu() -> None:
    # theta = 2: 2.5 exceeds; 1.85 is within 10 % below; 1.7 is ok; NaN is ok
    assert statuses(np.array([2.5, 1.85, 1.7, np.nan, 2.0]), 2.0, 0.1) == [
        "exceed", "near", "ok", "ok", "near"]


def test_isolated_marginal_exceed_is_minor() -> None:
    vals = np.array([0.1, 1.05, 0.1, 0.1])
    st = statuses(vals, 1.0)
    (r,) = runs("ldlj", vals, st, 1.0, 0.5)
    assert r.status == "exceed" and r.severity == "minor" and r.segments == (1,)


def test_two_consecutive_exceeds_are_one_major() -> None:
    vals = np.array([0.1, 1.1, 1.2, 0.1])
    rs = runs("ldlj", vals, statuses(vals, 1.0), 1.0, 0.5)
    assert len(rs) == 1 and rs[0].severity == "major" and rs[0].segments == (1, 2)
    assert rs[0].peak == pytest.approx(1.2)


def test_three_scattered_exceeds_are_one_major_repeated_run() -> None:
    vals = np.array([1.1, 0.1, 1.12, 0.1, 1.1])
    (r,) = runs("ldlj", vals, statuses(vals, 1.0), 1.0, 0.5)
    assert r.severity == "major" and r.segments == (0, 2, 4)
    assert r.peak == pytest.approx(1.12)


def test_two_scattered_exceeds_stay_minor_and_a_long_run_counts_apart() -> None:
    vals = np.array([1.1, 0.1, 1.1, 0.1])
    assert [r.severity for r in runs("ldlj", vals, statuses(vals, 1.0), 1.0, 0.5)] == [
        "minor", "minor"]
    vals = np.array([1.1, 0.1, 1.2, 1.2, 0.1, 1.1])  # a 2-run plus two isolated: 4 segments
    rs = runs("ldlj", vals, statuses(vals, 1.0), 1.0, 0.5)
    assert [(r.segments, r.severity) for r in rs] == [((0, 5), "major"), ((2, 3), "major")]


def test_single_exceed_beyond_spread_is_major() -> None:
    vals = np.array([0.1, 1.6, 0.1])
    (r,) = runs("gripper_chatter", vals, statuses(vals, 1.0), 1.0, 0.5)
    assert r.severity == "major"


def test_near_neighbours_stay_apart_from_the_exceeding_run() -> None:
    vals = np.array([0.95, 1.3, 1.3, 0.95, 0.1])  # near, exceed, exceed, near
    rs = runs("static_fraction", vals, statuses(vals, 1.0), 1.0, 1.0)
    assert [(r.status, r.segments) for r in rs] == [
        ("near", (0,)), ("exceed", (1, 2)), ("near", (3,))]
    assert rs[1].severity == "major" and not rs[0].is_error


def test_near_only_run_is_not_an_error() -> None:
    vals = np.array([0.95, 0.96, 0.1])
    (r,) = runs("ldlj", vals, statuses(vals, 1.0), 1.0, 1.0)
    assert r.status == "near" and not r.is_error
