"""Gripper chatter: hysteresis binarization, transition counts, rates per second."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dqaf_tui.analysis.metrics import METRICS, MetricConfig, MetricInput, compute
from dqaf_tui.analysis.metrics.chatter import hysteresis
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile

CHAT = METRICS["gripper_chatter"]
INSPIRE = get_profile("g1_inspire")
FPS = 30.0


def episode(right: np.ndarray, left: np.ndarray | None = None, profile: str = "g1_inspire"
            ) -> Episode:
    """Arms still, hands commanded with the given closures (0 open .. 1 closed)."""
    prof = get_profile(profile)
    n = len(right)
    cmd = np.zeros((n, prof.dim))
    sl = prof.slices()
    for part, c in (("right_hand", right), ("left_hand", left)):
        if part not in sl:
            continue
        c = np.zeros(n) if c is None else c
        if prof.hand.value == "inspire":  # 1 = open
            cmd[:, sl[part]] = (1.0 - c)[:, None]
        else:  # Dex1: 5.4 = open
            cmd[:, sl[part]] = (5.4 * (1.0 - c))[:, None]
    return Episode("e", Path("e"), SourceFormat.LEROBOT, prof, FPS, np.arange(n) / FPS,
                   cmd.copy(), cmd)


def rate(ep: Episode, config: MetricConfig | None = None) -> float | None:
    inp = MetricInput.from_episode(ep, config)
    return CHAT.window(inp, CHAT.steps(inp), 0, inp.n)


def square(lengths: list[int], lo: float, hi: float) -> np.ndarray:
    return np.concatenate([np.full(k, hi if i % 2 else lo) for i, k in enumerate(lengths)])


def test_hysteresis_holds_inside_the_band_and_starts_from_the_first_decision() -> None:
    c = np.array([0.5, 0.5, 0.7, 0.5, 0.45, 0.3, 0.55, 0.61])
    assert hysteresis(c, 0.6, 0.4).tolist() == [1, 1, 1, 1, 1, 0, 0, 1]
    assert hysteresis(np.full(5, 0.5), 0.6, 0.4).tolist() == [0] * 5


def test_one_grasp_and_release_in_ten_seconds() -> None:
    c = square([100, 100, 100], 0.0, 0.9)  # open, closed, open: 2 transitions
    assert rate(episode(c)) == 2 / 10.0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.integers(3, 40), min_size=2, max_size=25), st.floats(0.0, 0.5),
       st.floats(0.1, 0.5), st.floats(0.0, 0.19), st.integers(0, 2**31 - 1))
def test_square_wave_transitions_are_counted_exactly_despite_noise(
        lengths: list[int], lo: float, span: float, noise: float, seed: int) -> None:
    # Noise below a fifth of the span cannot cross a band, wherever P1/P99 fall.
    c = square(lengths, lo, lo + span)
    c = c + noise * span * np.random.default_rng(seed).uniform(-1, 1, c.size)
    inp = MetricInput.from_episode(episode(np.clip(c, 0.0, 1.0)))
    ev = CHAT.steps(inp)
    expected = len(lengths) - 1
    assert int(ev.arrays["transitions"].sum()) == expected
    assert abs(CHAT.window(inp, ev, 0, inp.n) - expected / (c.size / FPS)) < 1e-12


def test_noise_around_the_middle_after_a_grasp_is_not_chatter() -> None:
    rng = np.random.default_rng(3)
    hover = 0.5 + rng.uniform(-0.08, 0.08, 200)  # inside the 40..60 % band
    c = np.concatenate([np.zeros(50), np.ones(50), hover])
    ev = CHAT.steps(MetricInput.from_episode(episode(c)))
    assert int(ev.arrays["transitions"].sum()) == 1
    # Without hysteresis (one threshold at 50 %) the hover would toggle constantly.
    plain = np.abs(np.diff((c > 0.5).astype(int))).sum()
    assert plain > 50


def test_a_large_object_grasped_at_45_percent_still_counts() -> None:
    c = square([60, 90, 60], 0.0, 0.45)
    assert rate(episode(c)) == 2 / 7.0


def test_calibrated_range_replaces_the_observed_one() -> None:
    c = square([60, 90, 60], 0.0, 0.45)  # 0.45 < 60 % of the calibrated [0, 1]
    config = MetricConfig(hand_range={"right_hand": (0.0, 1.0)})
    inp = MetricInput.from_episode(episode(c), config)
    ev = CHAT.steps(inp)
    assert CHAT.window(inp, ev, 0, inp.n) == 0.0
    assert (ev.scalars["right_hand_lo"], ev.scalars["right_hand_hi"]) == (0.0, 1.0)


def test_a_hand_that_never_moves_has_no_transitions() -> None:
    rng = np.random.default_rng(0)
    c = 0.3 + rng.uniform(-0.02, 0.02, 300)  # range 0.04 < 0.05
    inp = MetricInput.from_episode(episode(c))
    ev = CHAT.steps(inp)
    assert CHAT.window(inp, ev, 0, inp.n) == 0.0
    assert any("right_hand: closure range" in n for n in ev.notes)


def test_hands_are_summed_and_the_binary_states_are_evidence() -> None:
    right = square([30, 30, 30, 30], 0.0, 1.0)  # 3 transitions
    left = square([60, 60], 0.1, 0.8)  # 1 transition
    inp = MetricInput.from_episode(episode(right, left))
    ev = CHAT.steps(inp)
    assert CHAT.window(inp, ev, 0, 120) == 4 / 4.0
    assert ev.arrays["state_left_hand"].tolist() == [0] * 60 + [1] * 60
    assert np.flatnonzero(ev.arrays["transitions"]).tolist() == [30, 60, 90]
    assert ev.arrays["transitions"][60] == 2


def test_dex1_gripper_uses_its_own_closure() -> None:
    c = square([30, 30, 30], 0.0, 1.0)
    assert rate(episode(c, profile="g1_dex1")) == 2 / 3.0


def test_robot_without_hands_is_undefined() -> None:
    assert rate(episode(np.zeros(30), profile="g1_nohand")) is None


def test_consecutive_windows_share_out_the_transitions() -> None:
    c = square([20, 25, 10, 40, 15, 30, 10], 0.0, 1.0)  # 150 samples, 6 transitions
    inp = MetricInput.from_episode(episode(c))
    cuts = [(0, 30), (30, 60), (60, 90), (90, 120), (120, 150)]
    vals = compute(inp, [*cuts, (0, 150)])
    per = vals.windows["gripper_chatter"]
    counts = per[:5] * 1.0  # 30 samples = 1 s
    assert np.allclose(counts, [1, 2, 0, 2, 1])
    assert per[5] == vals.episode["gripper_chatter"] == 6 / 5.0


def test_a_non_finite_hand_value_is_not_a_closed_hand() -> None:
    c = np.zeros(90)
    ep = episode(c)
    ep.command[40, 20] = np.inf  # one Inspire joint of the right hand
    ep.command[50:53, 21:23] = np.nan
    inp = MetricInput.from_episode(ep)
    assert np.array_equal(inp.hands["right_hand"], c)
    assert CHAT.window(inp, CHAT.steps(inp), 0, 90) == 0.0
    assert any("4 NaN/inf closure samples interpolated (right_hand)" in n for n in inp.notes)


def test_a_one_sample_glitch_does_not_set_the_range() -> None:
    c = np.zeros(300)
    c[150] = 0.9  # 0.3 % of the samples, below the P99 the range is read from
    assert rate(episode(c)) == 0.0
    c[150:160] = 0.9  # a third of a second: a real, brief grasp
    assert rate(episode(c)) == 2 / 10.0
