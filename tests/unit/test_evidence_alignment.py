"""An evidence item is named after the plan step it happened in: the semantic update
nearest to its window's midpoint, and for a run over several segments, nearest to its
worst segment's midpoint (a 5 s run whose violation fills its first half belongs to
the step of that half)."""

from __future__ import annotations

from pathlib import Path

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


def test_the_joints_of_a_run_are_counted_over_its_own_segments() -> None:
    """A recurring run's segments need not be adjacent (2, 7, 12): a joint at its limit
    only in the ok segments between them is not one of the run's."""
    import numpy as np

    from dqaf_tui.analysis.metrics import MetricConfig
    from dqaf_tui.analysis.metrics.inputs import MetricInput
    from dqaf_tui.analysis.metrics.saturation import joints_at_limits
    from dqaf_tui.episode import Episode, SourceFormat
    from dqaf_tui.robots import get_profile

    g1 = get_profile("g1_inspire")
    n, fps = 300, 30.0
    lo, hi = g1.limits()
    q = np.tile(0.5 * (lo + hi), (n, 1)) + 0.01 * np.sin(np.arange(n))[:, None]
    yaw = g1.joint_names.index("kRightWristYaw")
    elbow = g1.joint_names.index("kLeftElbow")
    q[0:30, yaw] = hi[yaw]          # in the run's first span
    q[100:160, elbow] = hi[elbow]   # only between the run's spans
    ep = Episode("e", Path("e"), SourceFormat.UNITREE_JSON, g1, fps, np.arange(n) / fps,
                 q.copy(), q.copy())
    inp = MetricInput.from_episode(ep, MetricConfig())
    found = joints_at_limits(inp, [(0, 75), (200, 275)])
    assert [name for name, _ in found] == ["kRightWristYaw"], found
    assert abs(found[0][1] - 1.0) < 1e-9
    assert "kLeftElbow" in [name for name, _ in joints_at_limits(inp, [(0, 300)])]
