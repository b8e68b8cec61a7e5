"""Action range saturation against hand-computed values and its properties."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dqaf_tui.analysis.metrics import METRICS, MetricConfig, MetricInput, compute
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import generic_profile, get_profile

G1 = get_profile("g1_inspire")
LOWER, UPPER = (a[:14] for a in G1.limits())
MID, RANGE = (LOWER + UPPER) / 2, UPPER - LOWER
SAT = METRICS["action_saturation"]


def g1_episode(arms: np.ndarray, fps: float = 30.0) -> Episode:
    """A G1 Inspire episode with the given (N, 14) arm command, hands open."""
    n = arms.shape[0]
    cmd = np.ones((n, G1.dim))
    cmd[:, :14] = arms
    return Episode("e", Path("e"), SourceFormat.LEROBOT, G1, fps, np.arange(n) / fps,
                   cmd.copy(), cmd)


def two_joint_episode(cmd: np.ndarray, lower: list[float], upper: list[float]) -> Episode:
    prof = generic_profile("two", ["j1", "j2"], np.array(lower), np.array(upper))
    n = cmd.shape[0]
    return Episode("e", Path("e"), SourceFormat.LEROBOT, prof, 30.0, np.arange(n) / 30.0,
                   cmd.copy(), cmd)


def value(ep: Episode, config: MetricConfig | None = None) -> float | None:
    inp = MetricInput.from_episode(ep, config)
    return SAT.window(inp, SAT.steps(inp), 0, inp.n)


def test_quarter_of_steps_in_one_of_two_dims_is_one_eighth() -> None:
    # Range [-1, 1] -> margin 0.04: 25 of 100 steps at 0.97 (within 0.04 of 1).
    n = 100
    j1 = np.linspace(-0.5, 0.5, n)
    j1[:25] = 0.97
    j2 = np.linspace(-0.3, 0.3, n)
    ep = two_joint_episode(np.column_stack([j1, j2]), [-1.0, -1.0], [1.0, 1.0])
    assert value(ep) == 0.125


def test_margin_is_two_percent_of_each_joints_range() -> None:
    # kLeftElbow [-1.0472, 2.0944]: range 3.1416, margin 0.062832.
    arms = np.tile(MID, (40, 1)) + np.linspace(0, 0.1, 40)[:, None]
    arms[:10, 3] = UPPER[3] - 0.0628  # inside the margin
    arms[10:20, 3] = UPPER[3] - 0.0630  # just outside
    arms[20:30, 3] = LOWER[3] + 0.0628  # inside, at the lower bound
    expected = 20 / 40 / 14
    assert abs(value(g1_episode(arms)) - expected) < 1e-12
    assert abs(value(g1_episode(arms), MetricConfig(saturation_margin=0.03))
               - 30 / 40 / 14) < 1e-12


def test_sine_spanning_most_of_the_range_does_not_saturate() -> None:
    # Self-derived bounds would score ~0.29 here; URDF bounds give 0.
    t = np.arange(450) / 30
    arms = MID + 0.4 * RANGE * np.sin(2 * np.pi * 0.5 * t)[:, None]
    assert value(g1_episode(arms)) == 0.0


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 200), st.floats(0.05, 0.95), st.integers(0, 2**31 - 1))
def test_commands_well_inside_the_limits_score_zero(n: int, width: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    u = rng.uniform(-0.5, 0.5, (n, 14)) * width * 0.9  # within 45 % of the range of MID
    assert value(g1_episode(MID + u * RANGE)) == 0.0


@settings(max_examples=40, deadline=None)
@given(st.integers(2, 200), st.booleans(), st.floats(0.0, 1.0), st.integers(0, 2**31 - 1))
def test_commands_pinned_at_a_limit_score_one(n: int, upper: bool, jitter: float,
                                              seed: int) -> None:
    rng = np.random.default_rng(seed)
    wiggle = jitter * 0.019 * RANGE * rng.uniform(0, 1, (n, 14))
    arms = UPPER - wiggle if upper else LOWER + wiggle
    assert value(g1_episode(arms)) == 1.0


def test_command_beyond_a_bound_is_saturated() -> None:
    arms = np.tile(MID, (20, 1)) + np.linspace(0, 0.1, 20)[:, None]
    arms[:5, 0] = UPPER[0] + 0.3
    assert abs(value(g1_episode(arms)) - 5 / 20 / 14) < 1e-12


def test_constant_dimensions_and_unknown_bounds_are_excluded_and_listed() -> None:
    n = 60
    j1 = np.linspace(-0.9, 0.9, n)
    j1[:30] = 0.99  # half the steps near the upper bound
    j2 = np.full(n, 0.2)  # constant mid-range: excluded, would halve the value
    ep = two_joint_episode(np.column_stack([j1, j2]), [-1.0, -1.0], [1.0, 1.0])
    inp = MetricInput.from_episode(ep)
    ev = SAT.steps(inp)
    assert SAT.window(inp, ev, 0, n) == 0.5
    assert ev.excluded == ["j2: constant over the episode"]
    assert ev.scalars["valid_dims"] == 1

    ep = two_joint_episode(np.column_stack([j1, j1]), [-1.0, float("nan")], [1.0, 1.0])
    inp = MetricInput.from_episode(ep)
    ev = SAT.steps(inp)
    assert SAT.window(inp, ev, 0, n) == 0.5
    assert ev.excluded == ["j2: no known position limits"]


def test_no_valid_dimension_is_undefined_not_zero() -> None:
    ep = two_joint_episode(np.zeros((30, 2)), [float("nan")] * 2, [float("nan")] * 2)
    inp = MetricInput.from_episode(ep)
    ev = SAT.steps(inp)
    assert SAT.window(inp, ev, 0, 30) is None
    assert "no valid arm dimension" in ev.notes[0]


def test_constant_command_at_a_bound_is_kept_as_saturated() -> None:
    arms = np.tile(MID, (50, 1)) + np.linspace(0, 0.2, 50)[:, None]
    arms[:, 5] = LOWER[5]  # pinned all along
    inp = MetricInput.from_episode(g1_episode(arms))
    ev = SAT.steps(inp)
    assert ev.scalars["valid_dims"] == 14
    assert abs(SAT.window(inp, ev, 0, 50) - 1 / 14) < 1e-12


def test_hands_resting_open_do_not_count() -> None:
    # Inspire hands at 1.0 = their open limit, the arms mid-range: nothing saturates.
    arms = np.tile(MID, (30, 1)) + np.linspace(0, 0.1, 30)[:, None]
    assert value(g1_episode(arms)) == 0.0


def test_windows_localise_and_whole_window_equals_episode() -> None:
    n = 90
    arms = np.tile(MID, (n, 1)) + np.linspace(0, 0.1, n)[:, None]
    arms[:30, 0] = UPPER[0]
    arms[:30, 7] = UPPER[7]
    inp = MetricInput.from_episode(g1_episode(arms))
    vals = compute(inp, [(0, 30), (30, 60), (60, 90), (0, 90)])
    seg = vals.windows["action_saturation"]
    assert np.allclose(seg, [2 / 14, 0.0, 0.0, 2 / 14 / 3])
    assert seg[3] == vals.episode["action_saturation"]
    ev = vals.evidence["action_saturation"]
    assert ev.arrays["saturated"][:30].all() and not ev.arrays["saturated"][30:].any()
    assert np.allclose(ev.arrays["fraction"][:30], 2 / 14)
