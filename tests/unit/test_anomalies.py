"""Trace-derived semantic anomalies: hand-built traces with known answers, then the
kinematic traces of the synthetic episodes of ``synthetic_reaches``."""

from __future__ import annotations

import pytest
from synthetic_reaches import backtracked, incomplete, reference, reference_task, stalled, warped

from dqaf_tui.analysis.anomalies import AnomalyRules, trace_anomalies
from dqaf_tui.analysis.backends import update_times
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.report import SemanticUpdate


def trace(*rows: tuple[float, float, int], source: str = "kinematic") -> list[SemanticUpdate]:
    return [SemanticUpdate(t=t, progress=p, subtask=i, completion=0.0, source=source)
            for t, p, i in rows]


DONE = (17.5, 100.0, 5)


def test_a_clean_completed_trace_has_no_anomaly() -> None:
    tr = trace((2.5, 18, 1), (5, 36, 2), (7.5, 55, 3), (10, 72, 4), (12.5, 90, 5), (15, 100, 5))
    assert trace_anomalies(tr, 5, 15.2) == []
    assert trace_anomalies([], 5, 10.0) == []


def test_a_sustained_drop_is_a_progress_drop() -> None:
    tr = trace((2.5, 20, 2), (5, 50, 3), (7.5, 38, 3), (10, 35, 3), (12.5, 60, 4), (15, 80, 5),
               DONE)
    (e,) = trace_anomalies(tr, 5, 17.6)
    assert (e.metric, e.t_start, e.t_end, e.value, e.threshold) == \
        ("progress_drop", 5.0, 10.0, 15.0, 10.0)
    assert (e.kind, e.status, e.severity, e.subtask, e.source, e.id) == \
        ("semantic", "exceed", "major", 3, "kinematic", "S1")


def test_a_drop_over_one_update_is_not_sustained() -> None:
    tr = trace((2.5, 20, 2), (5, 50, 3), (7.5, 38, 3), (10, 55, 3), (12.5, 80, 5), DONE)
    assert trace_anomalies(tr, 5, 17.6) == []
    assert trace_anomalies(tr, 5, 17.6, AnomalyRules(drop_updates=1))[0].metric == \
        "progress_drop"


def test_the_subtask_going_back_is_backtracking() -> None:
    tr = trace((2.5, 20, 2), (5, 45, 3), (7.5, 38, 2), (10, 39, 2), (12.5, 50, 3), (15, 80, 5),
               DONE, source="vlm")
    (e,) = trace_anomalies(tr, 5, 17.6)
    assert (e.metric, e.t_start, e.t_end, e.subtask, e.source) == \
        ("backtracking", 5.0, 10.0, 3, "vlm")
    assert e.value == pytest.approx(7.0) and "from step 3 to step 2" in e.detail


def test_a_boundary_flicker_is_not_backtracking() -> None:
    tr = trace((2.5, 20, 2), (5, 40.5, 3), (7.5, 39.5, 2), (10, 60, 4), (12.5, 80, 5), DONE)
    assert trace_anomalies(tr, 5, 17.6) == []


def test_a_drop_during_backtracking_is_one_item() -> None:
    tr = trace((2.5, 30, 2), (5, 62, 4), (7.5, 30, 2), (10, 25, 2), (12.5, 70, 4), (15, 90, 5),
               DONE)
    (e,) = trace_anomalies(tr, 5, 17.6)
    assert e.metric == "backtracking" and e.value == pytest.approx(37.0)
    assert (e.t_start, e.t_end) == (5.0, 10.0) and "fell from 62" in e.detail


def test_no_gain_for_five_seconds_is_a_stall() -> None:
    tr = trace((2.5, 20, 2), (5, 40, 3), (7.5, 40, 3), (10, 41, 3), (12.5, 60, 4), (15, 80, 5),
               DONE)
    (e,) = trace_anomalies(tr, 5, 17.6)
    # the 19 points of [10, 12.5] took 19 / 8 s at the 8 points/s of [12.5, 15]
    assert (e.metric, e.t_start, e.subtask) == ("stall", 5.0, 3)
    assert e.t_end == pytest.approx(10 + 2.5 - 19 / 8) and e.value == pytest.approx(5.125)


def test_a_stall_extends_into_the_partial_intervals_around_it() -> None:
    # 6 s hold from 8 s: 3.3 points gained in [7.5, 10] at the preceding rate of 6.4/s
    # (0.52 s of motion), 6.7 in [12.5, 15] at the following 6.4/s (1.05 s).
    tr = trace((2.5, 24, 2), (5, 40, 3), (7.5, 56, 3), (10, 59.3, 3), (12.5, 59.3, 3),
               (15, 66, 4), (17.5, 82, 5), (20, 100, 5))
    (e,) = trace_anomalies(tr, 5, 20.1)
    assert e.metric == "stall"
    assert e.t_start == pytest.approx(10 - (2.5 - 3.3 / 6.4), abs=1e-3)
    assert e.t_end == pytest.approx(12.5 + (2.5 - 6.7 / 6.4), abs=1e-3)
    assert e.value == pytest.approx(e.t_end - e.t_start, abs=2e-3) and e.value > 5.0


def test_a_short_pause_is_no_stall() -> None:
    tr = trace((2.5, 20, 2), (5, 40, 3), (7.5, 41, 3), (10, 60, 4), (12.5, 80, 5), DONE)
    assert trace_anomalies(tr, 5, 17.6) == []


def test_an_idle_start_is_a_stall_and_a_finished_hold_is_not() -> None:
    tr = trace((2.5, 0, 1), (5, 0.5, 1), (7.5, 30, 2), (10, 60, 4), (12.5, 95, 5), (15, 95, 5),
               (17.5, 96, 5))
    (e,) = trace_anomalies(tr, 5, 17.6)
    assert (e.metric, e.t_start, e.subtask) == ("stall", 0.0, 1)


def test_stalls_one_update_apart_merge() -> None:
    # flat 5-10 s, a 3-point twitch in 10-12.5 s, flat 12.5-17.5 s: one stall; it starts
    # at 3.75 s: the 10 points of [2.5, 5] took 1.25 s at the 8 points/s of [0, 2.5]
    tr = trace((2.5, 20, 2), (5, 30, 2), (7.5, 30, 2), (10, 30, 2), (12.5, 33, 2),
               (15, 33, 2), (17.5, 33, 2), (20, 60, 3), (22.5, 100, 5))
    stalls = [e for e in trace_anomalies(tr, 5, 22.6) if e.metric == "stall"]
    assert len(stalls) == 1
    assert stalls[0].t_start == pytest.approx(3.75) and stalls[0].t_end >= 17.5
    assert stalls[0].value == pytest.approx(stalls[0].t_end - 3.75)


@pytest.mark.parametrize(("last", "plan_len", "expected"), [
    ((15, 60, 3), 5, True),     # stopped mid-plan
    ((15, 95, 4), 5, True),     # high progress but the last step never reached
    ((15, 85, 5), 5, True),     # last step reached, not finished
    ((15, 92, 5), 5, False),
    ((15, 92, 1), 0, False),    # no plan: progress alone
])
def test_an_unfinished_plan_is_incomplete(last: tuple[float, float, int], plan_len: int,
                                          expected: bool) -> None:
    tr = trace((2.5, 15, 1), (5, 30, 2), (7.5, 45, 3), (10, 55, 3), (12.5, 58, 3), last)
    items = [e for e in trace_anomalies(tr, plan_len, 15.3) if e.metric == "incomplete"]
    assert bool(items) is expected
    if expected:
        e = items[0]
        assert (e.value, e.threshold, e.subtask, e.t_end) == (last[1], 90.0, last[2], 15.3)
        assert e.t_start <= 12.5 and e.severity == "major"


def test_ids_are_placeholders_in_time_order_and_deterministic() -> None:
    tr = trace((2.5, 20, 2), (5, 45, 3), (7.5, 30, 2), (10, 31, 2), (12.5, 31, 2),
               (15, 31, 2), (17.5, 50, 3))
    a, b = trace_anomalies(tr, 5, 17.6), trace_anomalies(list(reversed(tr)), 5, 17.6)
    assert a == b
    assert [e.id for e in a] == [f"S{k}" for k in range(1, len(a) + 1)]
    assert [e.t_start for e in a] == sorted(e.t_start for e in a)
    assert {e.metric for e in a} == {"backtracking", "stall", "incomplete"}


def test_sources_of_the_rows_in_the_window_are_named() -> None:
    tr = trace((2.5, 20, 2), (5, 45, 3)) + trace((7.5, 30, 2), source="vlm") + \
        trace((10, 31, 2), (12.5, 60, 4), (15, 92, 5))
    (e,) = trace_anomalies(tr, 5, 15.1)
    assert e.metric == "backtracking" and e.source == "kinematic+vlm"


# --- from kinematic traces of synthetic episodes --------------------------------------

@pytest.fixture(scope="module")
def kinematic() -> KinematicProgress:
    return KinematicProgress([reference()], reference_task())


def _items(kp: KinematicProgress, ep_factory) -> list:  # type: ignore[no-untyped-def]
    ep = ep_factory()
    task = reference_task()
    return trace_anomalies(kp.trace(ep, task, update_times(ep.duration, 2.5)), 5, ep.duration)


def test_kinematic_backtracking_is_found_in_its_window(kinematic: KinematicProgress) -> None:
    items = _items(kinematic, backtracked)   # back 8-10.5 s, redone until 15.5 s
    hits = [e for e in items if e.metric in ("backtracking", "progress_drop")]
    assert len(hits) == 1 and hits[0].t_start >= 8.0 - 2.5 and hits[0].t_end <= 15.5 + 2.5
    assert not [e for e in items if e.metric in ("incomplete", "stall")]


def test_kinematic_incomplete_episode(kinematic: KinematicProgress) -> None:
    (e,) = _items(kinematic, incomplete)
    assert e.metric == "incomplete" and 50 <= (e.value or 0) <= 70


def test_kinematic_stall_is_found_in_its_window(kinematic: KinematicProgress) -> None:
    (e,) = _items(kinematic, stalled)        # still from 8 s to 14 s
    assert e.metric == "stall" and e.value is not None and e.value >= 5.0
    assert 7.0 <= e.t_start <= 9.0 and 13.0 <= e.t_end <= 15.0


def test_kinematic_clean_copies_have_no_anomaly(kinematic: KinematicProgress) -> None:
    for f in (0.7, 1.0, 1.4):
        assert _items(kinematic, lambda f=f: warped(f)) == []
