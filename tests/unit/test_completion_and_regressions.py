"""Completion settled by the final pose, regressions fused with retraces, medoid
references."""

from __future__ import annotations

import numpy as np

from dqaf_tui.analysis.completion import settle
from dqaf_tui.analysis.progress import EndState
from dqaf_tui.analysis.reference_choice import medoids
from dqaf_tui.analysis.regressions import fuse
from dqaf_tui.analysis.retrace import Retrace
from dqaf_tui.analysis.score import plan_completed
from dqaf_tui.report import Evidence, SemanticUpdate

MATCH = EndState(distance=0.4, tolerance=1.0)
FAR = EndState(distance=1.4, tolerance=1.0)


def row(t: float, p: float, i: int) -> SemanticUpdate:
    return SemanticUpdate(t=t, progress=p, subtask=i, completion=0.0, source="kinematic")


FINISHED_THEN_REST = [row(2.5, 20, 2), row(5, 60, 4), row(7.5, 98, 5), row(10, 55, 3),
                      row(11, 52, 3)]


def test_a_finished_take_back_at_rest_is_complete() -> None:
    rows, note = settle(FINISHED_THEN_REST, 5, MATCH)
    assert plan_completed(rows, 5) and note and "final pose" in note
    assert [u.progress for u in rows] == [20, 60, 98, 98, 100.0]
    assert rows[-1].subtask == 5 and "the task is done" in rows[-1].rationale
    assert rows[:3] == FINISHED_THEN_REST[:3]       # before the peak: untouched


def test_the_final_pose_must_match_and_the_task_must_have_been_carried_far() -> None:
    assert settle(FINISHED_THEN_REST, 5, FAR) == (FINISHED_THEN_REST, None)
    assert settle(FINISHED_THEN_REST, 5, None) == (FINISHED_THEN_REST, None)
    halfway = [row(2.5, 20, 2), row(5, 50, 3), row(7.5, 52, 3)]   # a take cut at half
    assert settle(halfway, 5, MATCH) == (halfway, None)
    done = [row(2.5, 40, 3), row(5, 100, 5)]
    assert settle(done, 5, MATCH) == (done, None)                 # nothing to settle


def item(metric: str, a: float, b: float, source: str = "kinematic") -> Evidence:
    return Evidence(id="", kind="semantic", metric=metric, value=20.0, status="exceed",
                    severity="major", t_start=a, t_end=b, source=source, detail=metric)


def retrace(a: float, b: float) -> Retrace:
    return Retrace(t_start=a, t_turn=(a + b) / 2, t_end=b, back_s=2.0, distance=0.4,
                   speed_back=1.0, speed_forward=1.0, cost=0.1, detail="went back")


def test_a_retrace_confirms_a_regression_and_stands_alone_too() -> None:
    out = fuse([item("backtracking", 5.0, 10.0), item("stall", 12.0, 18.0)],
               [retrace(6.0, 11.0), retrace(20.0, 24.0)])
    confirmed, stall, alone = out
    assert (confirmed.metric, confirmed.severity, confirmed.source) == \
        ("backtracking", "major", "kinematic+trajectory")
    assert (confirmed.t_start, confirmed.t_end, confirmed.value) == (5.0, 11.0, 20.0)
    assert stall.metric == "stall" and stall.severity == "major"
    assert (alone.metric, alone.source, alone.severity, alone.value) == \
        ("backtracking", "trajectory", "major", 2.0)


def test_an_unconfirmed_kinematic_regression_is_minor_a_vlm_one_stays_major() -> None:
    (kin,) = fuse([item("progress_drop", 5.0, 10.0)], [])
    assert kin.severity == "minor" and "not confirmed" in kin.detail
    (vlm,) = fuse([item("backtracking", 5.0, 10.0, source="vlm")], [])
    assert vlm.severity == "major"


def test_medoids_start_with_the_most_typical_and_cover_the_rest() -> None:
    # four takes in a row and an outlier: 2 is the most typical, 4 the one it leaves out
    pos = np.array([0.0, 1.0, 2.0, 3.0, 10.0])
    d = np.abs(pos[:, None] - pos[None, :])
    assert medoids(d, 1) == [2]
    assert medoids(d, 2) == [2, 4]
    assert medoids(d, 2, first=0) == [0, 4]
    assert medoids(d, 3) == [2, 4, 0]          # ties go to the earlier take
    assert sorted(medoids(d, 9)) == [0, 1, 2, 3, 4]
