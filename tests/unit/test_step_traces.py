"""Per-step telemetry traces (``analysis.traces``) on the shipped samples, whose flaws
are known (``sample_episodes/pick_can/labels.csv``): each trace shows its flaw inside
the labelled window and not elsewhere, and ``binned`` reduces steps to columns as its
docstring says."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from dqaf_tui.analysis.metrics.chatter import hysteresis
from dqaf_tui.analysis.traces import StepTrace, binned, limit_distance, step_traces
from dqaf_tui.sources.unitree_json import read_unitree_episode

SAMPLES = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


@cache
def traces(name: str) -> dict[str, StepTrace]:
    return {t.metric: t for t in step_traces(read_unitree_episode(SAMPLES / name))}


def inside(trace: StepTrace, t0: float, t1: float) -> np.ndarray:
    return (trace.t >= t0) & (trace.t <= t1)


def test_the_four_traces_share_the_episode_time_axis() -> None:
    tr = traces("episode_0003")
    assert list(tr) == ["static_fraction", "gripper_chatter", "action_saturation", "ldlj"]
    n = len(tr["ldlj"].t)
    assert all(len(t.t) == n == len(t.values) for t in tr.values())
    assert tr["ldlj"].t[0] == 0.0 and np.all(np.diff(tr["ldlj"].t) > 0)


def test_a_stall_sits_under_the_still_threshold() -> None:
    speed = traces("episode_0001")["static_fraction"]
    (theta,) = speed.lines
    stall = inside(speed, 2.8, 5.8)  # the labelled stall 1.83-6.77 s, 1 s span inside
    assert np.all(speed.values[stall] < theta)
    moving = inside(speed, 8.0, 14.0)
    assert np.mean(speed.values[moving] > theta) > 0.6


def test_chatter_crosses_the_band_in_its_window_only() -> None:
    closure = traces("episode_0008")["gripper_chatter"]
    assert closure.band is not None
    lo, hi = closure.band
    state = hysteresis(closure.values, hi, lo)
    flips = np.flatnonzero(np.diff(state)) + 1
    in_window = inside(closure, 3.5, 4.9)[flips]
    assert in_window.sum() >= 3 and (~in_window).sum() <= 2  # a grasp and a release


def test_saturation_brings_the_limit_margin_under_the_line() -> None:
    margin = traces("episode_0005")["action_saturation"]
    (line,) = margin.lines
    assert np.nanmin(margin.values[inside(margin, 5.84, 7.43)]) < line
    assert np.nanmin(margin.values[~inside(margin, 5.3, 7.9)]) > line  # its ramps
    clean = traces("episode_0003")["action_saturation"]
    assert np.nanmin(clean.values) > line


def test_tremor_raises_the_jerk_level_in_its_window() -> None:
    jerk = traces("episode_0002")["ldlj"]
    during = np.nanmedian(jerk.values[inside(jerk, 6.1, 7.4)])
    before = np.nanmedian(jerk.values[inside(jerk, 1.0, 5.5)])
    assert during > before + 0.5  # log10: more than three times the jerk


def test_limit_distance_is_the_nearest_limit_as_a_fraction_of_range() -> None:
    cmd = np.array([[0.0, 5.0], [1.0, 9.0], [0.5, 9.9]])
    lower, upper = np.array([-1.0, 0.0]), np.array([1.0, 10.0])
    np.testing.assert_allclose(limit_distance(cmd, lower, upper), [0.5, 0.0, 0.01])
    still = np.array([[0.0, 5.0], [0.0, 5.0]])
    assert np.isnan(limit_distance(still, lower, upper)).all()


def test_binned_reduces_each_column_by_its_rule() -> None:
    t = np.array([0.0, 0.4, 1.0, 1.4, 3.9])
    v = np.array([1.0, 3.0, 2.0, np.nan, 5.0])
    peak = StepTrace("x", "", "m", t, v, 0.0, 5.0, reduce="max")
    np.testing.assert_array_equal(binned(peak, 4.0, 4), [3.0, 2.0, np.nan, 5.0])
    least = StepTrace("x", "", "m", t, v, 0.0, 5.0, reduce="min")
    np.testing.assert_array_equal(binned(least, 4.0, 4), [1.0, 2.0, np.nan, 5.0])
    mean = StepTrace("x", "", "m", t, v, 0.0, 5.0, reduce="mean")
    np.testing.assert_array_equal(binned(mean, 4.0, 4), [2.0, 2.0, np.nan, 5.0])
