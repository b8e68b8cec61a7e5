"""An evidence item is named after the plan step it happened in: the semantic update
nearest to its window's midpoint, and for a run over several segments, nearest to its
worst segment's midpoint (a 5 s run whose violation fills its first half belongs to
the step of that half)."""

from __future__ import annotations

from dqaf_tui.analysis.evidence import align
from dqaf_tui.report import Evidence, Segment, SemanticUpdate

TRACE = [SemanticUpdate(t=t, subtask=k, progress=p, completion=50.0)
         for t, k, p in ((2.5, 1, 15.0), (5.0, 3, 44.0), (7.5, 4, 69.0), (10.0, 5, 87.0))]


def _segments(values: list[float | None]) -> list[Segment]:
    return [Segment(index=j, t_start=2.5 * j, t_end=2.5 * (j + 1),
                    metrics={"action_saturation": v}, status={"action_saturation": "ok"})
            for j, v in enumerate(values)]


def _item(t0: float, t1: float, segments: list[int]) -> Evidence:
    return Evidence(id="", kind="telemetry", metric="action_saturation", value=0.116,
                    threshold=0.01, t_start=t0, t_end=t1, segments=segments)


def test_a_run_is_named_after_the_step_of_its_worst_segment() -> None:
    segments = _segments([0.0, 0.0, 0.116, 0.016, 0.0])
    (run,) = align([_item(5.0, 10.0, [2, 3])], TRACE, segments)
    assert run.subtask == 3, "the violation lies in 5.0-7.5 s, the lift"
    (late,) = align([_item(5.0, 10.0, [2, 3])], TRACE, _segments([0, 0, 0.016, 0.116, 0]))
    assert late.subtask == 4, "the violation lies in 7.5-10 s, the put-down"


def test_one_segment_or_no_segment_values_keep_the_window_midpoint() -> None:
    (one,) = align([_item(7.5, 10.0, [3])], TRACE, _segments([0, 0, 0, 0.116, 0]))
    assert one.subtask == 4  # midpoint 8.75: nearest update 7.5
    (bare,) = align([_item(5.0, 10.0, [2, 3])], TRACE)
    assert bare.subtask == 4  # midpoint 7.5, as the method states for one window
    (unknown,) = align([_item(5.0, 10.0, [2, 3])], TRACE, _segments([0, 0, None, None, 0]))
    assert unknown.subtask == 4
