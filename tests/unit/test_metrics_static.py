"""Static fraction: command speed against the episode's adaptive threshold."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dqaf_tui.analysis.metrics import METRICS, MetricConfig, MetricInput, compute
from dqaf_tui.analysis.metrics.static import static_window
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile

STATIC = METRICS["static_fraction"]
G1 = get_profile("g1_inspire")
FPS = 30.0
POSE = np.array([-0.7, 0.3, 0.0, 0.9, 0.0, 0.0, 0.0, -0.5, -0.3, 0.0, 1.0, 0.0, 0.0, 0.0])


def episode(arms: np.ndarray) -> Episode:
    n = arms.shape[0]
    cmd = np.ones((n, G1.dim))
    cmd[:, :14] = arms
    return Episode("e", Path("e"), SourceFormat.LEROBOT, G1, FPS, np.arange(n) / FPS,
                   cmd.copy(), cmd)


def circle(n: int, radius: float = 0.3, hz: float = 0.5) -> np.ndarray:
    """Right shoulder pitch/roll on a circle: constant speed 2 pi hz radius."""
    arms = np.tile(POSE, (n, 1))
    phase = 2 * np.pi * hz * np.arange(n) / FPS
    arms[:, 7] += radius * np.cos(phase)
    arms[:, 8] += radius * np.sin(phase)
    return arms


def measure(arms: np.ndarray, windows: list[tuple[int, int]] | None = None,
            config: MetricConfig | None = None) -> tuple[float | None, np.ndarray]:
    vals = compute(MetricInput.from_episode(episode(arms), config), windows or [])
    return vals.episode["static_fraction"], vals.windows["static_fraction"]


def test_window_is_about_one_second_and_odd() -> None:
    assert static_window(30.0, 1.0) == 31
    assert static_window(60.0, 1.0) == 61
    assert static_window(25.0, 1.0) == 25
    assert static_window(2.0, 1.0) == 3


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 1e-3), st.floats(0.0, 1e-3), st.integers(100, 600),
       st.integers(0, 2**31 - 1))
def test_held_pose_with_tracking_drift_is_static(walk: float, jitter: float, n: int,
                                                 seed: int) -> None:
    rng = np.random.default_rng(seed)
    drift = np.cumsum(rng.normal(0, walk, (n, 14)), axis=0) + rng.normal(0, jitter, (n, 14))
    value, _ = measure(POSE + drift)
    assert value is not None and value >= 0.95


@settings(max_examples=30, deadline=None)
@given(st.floats(0.1, 0.6), st.floats(0.2, 2.0), st.integers(100, 600))
def test_continuous_motion_is_not_static(radius: float, hz: float, n: int) -> None:
    value, _ = measure(circle(n, radius, hz))
    assert value == 0.0


def test_fast_back_and_forth_is_not_static_though_the_1s_fit_averages_it_away() -> None:
    arms = np.tile(POSE, (300, 1))
    arms[:, 10] += 0.15 * np.sin(2 * np.pi * 1.5 * np.arange(300) / FPS)  # elbow, 1.5 Hz
    inp = MetricInput.from_episode(episode(arms))
    ev = STATIC.steps(inp)
    assert np.median(ev.arrays["speed"]) < ev.scalars["theta_static"]  # the 1 s slope
    # Only the reversals, where the elbow really stops: |cos| < 4 theta / peak speed.
    assert ev.arrays["still"].mean() < 0.12
    assert STATIC.window(inp, ev, 0, 300) == 0.0
    loose = MetricInput.from_episode(episode(arms), MetricConfig(static_fast_factor=1e6))
    assert STATIC.steps(loose).arrays["still"].mean() > 0.5


def test_a_pose_held_exactly_throughout_is_caught_by_the_floor() -> None:
    value, _ = measure(np.tile(POSE, (300, 1)))
    assert value == 1.0


def test_stall_between_motions_is_localised() -> None:
    # 0-5 s circle, 5-11 s held (with drift), 11-15 s circle again.
    arms = circle(450)
    rng = np.random.default_rng(7)
    arms[150:330] = arms[150] + np.cumsum(rng.normal(0, 3e-4, (180, 14)), axis=0)
    arms[330:] += arms[329] - arms[330]
    # Windows clear of the half-second blur of the speed filter at each change.
    value, seg = measure(arms, [(0, 135), (165, 315), (345, 450)])
    assert abs(value - 180 / 450) < 31 / 450
    assert seg.tolist() == [0.0, 1.0, 0.0]


def test_adaptive_threshold_is_a_fraction_of_p95_with_a_floor() -> None:
    # A ramp of one joint at a constant 0.9 rad/s: P95 = 0.9, theta = max(0.05, 0.09).
    n = 120
    arms = np.tile(POSE, (n, 1))
    arms[:, 3] += 0.9 * np.arange(n) / FPS
    inp = MetricInput.from_episode(episode(arms))
    ev = STATIC.steps(inp)
    assert abs(ev.scalars["p95_speed"] - 0.9) < 1e-9
    assert abs(ev.scalars["theta_static"] - 0.09) < 1e-9
    assert np.allclose(ev.arrays["speed"], 0.9)
    slow = MetricInput.from_episode(episode(arms), MetricConfig(static_floor=1.0))
    ev = STATIC.steps(slow)
    assert ev.scalars["theta_static"] == 1.0
    assert STATIC.window(slow, ev, 0, n) == 1.0


def test_threshold_is_computed_once_for_the_whole_episode() -> None:
    # The slow middle is static relative to the fast ends, also in its own window.
    n = 450
    arms = np.tile(POSE, (n, 1))
    speed = np.where((np.arange(n) < 150) | (np.arange(n) >= 300), 1.0, 0.06)
    arms[:, 3] += np.cumsum(speed) / FPS
    _, seg = measure(arms, [(150 + 16, 300 - 16)])
    assert seg[0] == 1.0


def test_episode_shorter_than_the_speed_window_is_undefined() -> None:
    inp = MetricInput.from_episode(episode(circle(20)))
    ev = STATIC.steps(inp)
    assert STATIC.window(inp, ev, 0, 20) is None
    assert "fewer than the 31-sample speed window" in ev.notes[0]
