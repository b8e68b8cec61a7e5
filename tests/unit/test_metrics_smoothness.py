"""LDLJ and the Savitzky-Golay derivative filters behind it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dqaf_tui.analysis.metrics import METRICS, MetricConfig, MetricInput
from dqaf_tui.analysis.metrics.smoothness import savgol, savgol_matrices, smoother_window
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile

LDLJ = METRICS["ldlj"]
G1 = get_profile("g1_inspire")


def raw_input(x: np.ndarray, fs: float, config: MetricConfig | None = None) -> MetricInput:
    """A MetricInput over arm positions ``x`` (N,) or (N, A) without limits."""
    x = x.reshape(len(x), -1).astype(np.float64)
    a = x.shape[1]
    return MetricInput(t=np.arange(len(x)) / fs, fps=fs, dt=1 / fs, arm_cmd=x, arm_state=x,
                       arm_lower=np.full(a, np.nan), arm_upper=np.full(a, np.nan),
                       arm_names=tuple(f"j{i}" for i in range(a)), hands={},
                       config=config or MetricConfig())


def ldlj(inp: MetricInput, start: int = 0, stop: int | None = None) -> float | None:
    return LDLJ.window(inp, LDLJ.steps(inp), start, inp.n if stop is None else stop)


def min_jerk(n: int, amplitude: float = 0.5) -> np.ndarray:
    s = (np.arange(n) + 0.5) / n
    return amplitude * (10 * s**3 - 15 * s**4 + 6 * s**5)


def test_reference_speed_profile() -> None:
    # method.md: v(t) = exp(-5 t^2), t in [-1, 1), 100 Hz: standard LDLJ -5.81636.
    dt = 0.01
    t = np.arange(-1.0, 1.0, dt)
    x = np.cumsum(np.exp(-5 * t**2)) * dt
    value = ldlj(raw_input(x, 100.0))
    assert value is not None and abs(value - 5.816) < 0.05


@pytest.mark.parametrize(("fs", "seconds", "tol"), [(100.0, 4.0, 0.05), (30.0, 2.0, 0.1)])
def test_minimum_jerk_reach_is_ln_204_8(fs: float, seconds: float, tol: float) -> None:
    # Rest-to-rest minimum jerk: T^3 / v_max^2 * int jerk^2 = 720 / 1.875^2 = 204.8.
    assert abs(ldlj(raw_input(min_jerk(int(fs * seconds)), fs)) - math.log(204.8)) < tol


@settings(max_examples=30, deadline=None)
@given(st.floats(0.5, 10.0), st.integers(0, 3))
def test_dimensionless_in_amplitude_and_over_joints(scale: float, copies: int) -> None:
    x = min_jerk(90)
    base = ldlj(raw_input(x, 30.0))
    # Scaling the motion, or spreading it over several joints, leaves LDLJ unchanged.
    assert abs(ldlj(raw_input(scale * x, 30.0)) - base) < 1e-9
    spread = np.column_stack([x] * (copies + 1)) / math.sqrt(copies + 1)
    assert abs(ldlj(raw_input(spread, 30.0)) - base) < 1e-9


@settings(max_examples=30, deadline=None)
@given(st.floats(0.003, 0.05), st.floats(3.0, 9.0), st.floats(0.0, 6.28))
def test_tremor_added_to_a_smooth_reach_raises_ldlj(amp: float, freq: float,
                                                    phase: float) -> None:
    fs = 30.0
    n = 90
    x = min_jerk(n, 0.8)
    t = np.arange(n) / fs
    tremor = amp * np.sin(np.pi * t / t[-1]) * np.sin(2 * np.pi * freq * t + phase)
    smooth, shaky = ldlj(raw_input(x, fs)), ldlj(raw_input(x + tremor, fs))
    assert shaky > smooth + 0.5


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4), st.sampled_from([5, 7, 11]))
def test_filters_are_exact_on_cubics_including_the_edges(c: list[float], w: int) -> None:
    dt = 0.05
    t = np.arange(40) * dt
    x = (c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3)[:, None]
    d1 = c[1] + 2 * c[2] * t + 3 * c[3] * t**2
    assert np.allclose(savgol(x, w, 3, 1, dt)[:, 0], d1, atol=1e-8)
    assert np.allclose(savgol(x, w, 3, 3, dt)[:, 0], 6 * c[3], atol=1e-6)
    assert np.allclose(savgol(x, w, 3, 0, dt)[:, 0], x[:, 0], atol=1e-9)


def test_smoothing_window_follows_the_cutoff() -> None:
    assert smoother_window(30.0, 10.0) == 5
    assert smoother_window(100.0, 10.0) == 11
    assert smoother_window(100.0, 5.0) > smoother_window(100.0, 10.0)
    # The chosen window is 3 dB down at 10 Hz or below; the next shorter one is not.
    for w, down in ((11, True), (9, False)):
        centre = savgol_matrices(w, 3, 0)[0]
        f = np.linspace(0, 10.0, 200) / 100.0
        gain = np.abs(np.exp(-2j * np.pi * np.outer(f, np.arange(w) - w // 2)) @ centre)
        assert (gain < 2**-0.5).any() == down


def test_too_short_or_motionless_windows_are_undefined() -> None:
    inp = raw_input(min_jerk(60), 30.0)
    ev = LDLJ.steps(inp)
    assert LDLJ.window(inp, ev, 10, 14) is None  # 4 samples < the 5-sample filter
    assert LDLJ.window(inp, ev, 10, 15) is not None

    still = raw_input(np.full(60, 0.3) + 1e-5 * np.sin(np.arange(60)), 30.0)
    ev = LDLJ.steps(still)
    assert LDLJ.window(still, ev, 0, 60) is None
    assert any("never move" in n for n in ev.notes)

    short = raw_input(min_jerk(4), 30.0)
    ev = LDLJ.steps(short)
    assert LDLJ.window(short, ev, 0, 4) is None
    assert "fewer than the 5-sample smoothing filter" in ev.notes[0]


def test_constant_velocity_has_no_measurable_jerk() -> None:
    assert ldlj(raw_input(np.linspace(0, 1, 60), 30.0)) is None


def test_segment_values_read_the_episode_wide_derivatives() -> None:
    n = 150
    x = np.concatenate([min_jerk(n // 2), 0.5 + min_jerk(n // 2)])
    inp = raw_input(x, 30.0)
    ev = LDLJ.steps(inp)
    whole = LDLJ.window(inp, ev, 0, n)
    assert whole == ldlj(inp)
    # A segment is computed from the same per-step jerk, not from re-smoothing.
    a, b = 20, 95
    speed, jerk = ev.arrays["speed"][a:b], ev.arrays["jerk_sq"][a:b]
    expected = math.log(((b - a) / 30) ** 3 / speed.max() ** 2 * jerk.sum() / 30)
    assert abs(LDLJ.window(inp, ev, a, b) - expected) < 1e-12


def test_command_by_default_state_on_request() -> None:
    n = 90
    arms = np.zeros((n, 14))
    arms[:, 7] = min_jerk(n)
    cmd = np.ones((n, G1.dim))
    cmd[:, :14] = arms
    state = cmd.copy()
    state[:, 7] += 0.01 * np.sin(2 * np.pi * 7 * np.arange(n) / 30)  # the state trembles
    ep = Episode("e", Path("e"), SourceFormat.LEROBOT, G1, 30.0, np.arange(n) / 30, state, cmd)
    from_cmd = ldlj(MetricInput.from_episode(ep))
    from_state = ldlj(MetricInput.from_episode(ep, MetricConfig(ldlj_source="state")))
    assert abs(from_cmd - math.log(204.8)) < 0.15
    assert from_state > from_cmd + 1.0
