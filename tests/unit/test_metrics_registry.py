"""The metric registry, ``compute``, input cleaning, bad input and the real G1 data."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dqaf_tui.analysis.metrics import (
    METRICS,
    STILL_FOR_SMOOTHNESS,
    MetricConfig,
    MetricInput,
    compute,
)
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import generic_profile, get_profile

G1 = get_profile("g1_inspire")
LOWER, UPPER = (a[:14] for a in G1.limits())
MID = (LOWER + UPPER) / 2
FPS = 30.0


def episode(cmd: np.ndarray, state: np.ndarray | None = None, profile: str = "g1_inspire",
            t: np.ndarray | None = None) -> Episode:
    prof = get_profile(profile)
    n = cmd.shape[0]
    return Episode("e", Path("e"), SourceFormat.LEROBOT, prof, FPS,
                   np.arange(n) / FPS if t is None else t,
                   cmd.copy() if state is None else state, cmd)


def busy_episode(n: int, seed: int = 0) -> np.ndarray:
    """Arms moving smoothly, the right hand grasping twice, (N, 26)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    cmd = np.ones((n, G1.dim))
    cmd[:, :14] = MID + 0.4 * np.sin(2 * np.pi * rng.uniform(0.1, 0.4, 14) * t[:, None]
                                     + rng.uniform(0, 6, 14))
    cmd[:, 20:26] = (0.5 + 0.5 * np.cos(2 * np.pi * 0.2 * t))[:, None]
    return cmd


def test_registry_order_and_declared_constants() -> None:
    assert list(METRICS) == ["action_saturation", "ldlj", "gripper_chatter",
                             "static_fraction"]
    for name, m in METRICS.items():
        assert m.name == name and m.unit
        assert set(m.default_threshold) == {"episode", "segment"}
        assert set(m.threshold_floor) == set(m.spread_floor) == {"episode", "segment"}
        assert all(v > 0 for v in (*m.threshold_floor.values(), *m.spread_floor.values()))
        assert all(v >= m.threshold_floor[lv] for lv, v in m.default_threshold.items())


def test_compute_shapes_and_whole_window_equals_the_episode() -> None:
    cmd = busy_episode(450)
    inp = MetricInput.from_episode(episode(cmd))
    windows = [(i, i + 75) for i in range(0, 450, 75)] + [(0, 450)]
    vals = compute(inp, windows)
    for name in METRICS:
        assert vals.windows[name].shape == (7,)
        assert vals.episode[name] is not None
        assert vals.windows[name][-1] == vals.episode[name]
        for arr in vals.evidence[name].arrays.values():
            assert arr.shape == (450,)
    assert vals.episode["gripper_chatter"] == 6 / 15.0  # closes and opens 3 times


def test_windows_are_clipped_and_empty_ones_undefined() -> None:
    inp = MetricInput.from_episode(episode(busy_episode(150)))
    vals = compute(inp, [(-20, 75), (75, 500), (90, 90), (200, 300)])
    whole = compute(inp, [(0, 75), (75, 150)])
    for name in METRICS:
        assert np.array_equal(vals.windows[name][:2], whole.windows[name])
        assert np.isnan(vals.windows[name][2:]).all()


def test_nan_and_inf_samples_are_interpolated_and_noted() -> None:
    cmd = busy_episode(90)
    ramp = np.linspace(-0.5, 0.5, 90)
    cmd[:, 3] = ramp
    cmd[[10, 11, 40], 3] = [np.nan, np.inf, -np.inf]
    inp = MetricInput.from_episode(episode(cmd))
    assert np.allclose(inp.arm_cmd[:, 3], ramp)
    assert np.isfinite(inp.arm_state).all()
    assert any("3 NaN/inf command samples interpolated (kLeftElbow)" in n for n in inp.notes)


def test_all_nan_dimension_is_dropped_and_listed() -> None:
    cmd = busy_episode(90)
    cmd[:, 6] = np.nan
    inp = MetricInput.from_episode(episode(cmd))
    assert inp.arm_cmd.shape == (90, 13) and "kLeftWristYaw" not in inp.arm_names
    assert inp.excluded == ["kLeftWristYaw: no finite command sample"]
    vals = compute(inp, [])
    assert vals.evidence["action_saturation"].excluded[0].startswith("kLeftWristYaw")
    assert "excluded kLeftWristYaw: no finite command sample" in vals.notes


def test_missing_state_falls_back_to_the_command() -> None:
    cmd = busy_episode(60)
    state = cmd.copy()
    state[:, 7] = np.nan
    inp = MetricInput.from_episode(episode(cmd, state))
    assert np.array_equal(inp.arm_state[:, 7], inp.arm_cmd[:, 7])
    assert any("measured state missing for kRightShoulderPitch" in n for n in inp.notes)


def test_time_gaps_are_noted_and_durations_follow_the_timestamps() -> None:
    t = np.arange(60) / FPS
    t[30:] += 1.0  # 30 dropped frames
    inp = MetricInput.from_episode(episode(busy_episode(60), t=t))
    assert any("1 time gaps" in n for n in inp.notes)
    assert math.isclose(inp.duration(0, 60), 3.0)
    assert math.isclose(inp.duration(0, 30), 1.0)


def _hostile(n: int, seed: int, nan_rate: float, constant: bool) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cmd = busy_episode(max(n, 1), seed)[:n]
    if n:
        mask = rng.uniform(size=cmd.shape) < nan_rate
        cmd[mask] = rng.choice([np.nan, np.inf, -np.inf], size=int(mask.sum()))
        if constant:
            cmd[:, :14] = cmd[0, :14] if np.isfinite(cmd[0, :14]).all() else 0.0
    return cmd


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 80), st.integers(0, 2**31 - 1), st.floats(0.0, 1.0), st.booleans(),
       st.sampled_from(["g1_inspire", "g1_dex3", "g1_dex1", "g1_nohand"]))
def test_bad_input_never_raises_and_never_yields_nan(n: int, seed: int, nan_rate: float,
                                                     constant: bool, profile: str) -> None:
    prof = get_profile(profile)
    cmd = np.zeros((n, prof.dim))
    cmd[:, :14] = _hostile(n, seed, nan_rate, constant)[:, :14]
    inp = MetricInput.from_episode(episode(cmd, profile=profile))
    vals = compute(inp, [(0, n // 2), (n // 2, n), (0, n)])
    for name in METRICS:
        v = vals.episode[name]
        assert v is None or math.isfinite(v)
        w = vals.windows[name]
        assert not np.isinf(w).any()
        assert (np.isnan(w[2]) and v is None) or w[2] == v
    if n < 2:
        assert all(v is None for v in vals.episode.values())
        assert any("metrics are undefined" in s for s in vals.notes)


def test_generic_robot_without_limits_still_gets_motion_metrics() -> None:
    prof = generic_profile("so101", ["a", "b", "c", "gripper"])
    n = 120
    t = np.arange(n) / FPS
    cmd = np.column_stack([np.sin(t), np.cos(t), 0.5 * t, (t > 2).astype(float)])
    ep = Episode("e", Path("e"), SourceFormat.LEROBOT, prof, FPS, t, cmd.copy(), cmd)
    vals = compute(MetricInput.from_episode(ep), [])
    assert vals.episode["action_saturation"] is None
    assert vals.episode["ldlj"] is not None and vals.episode["static_fraction"] == 0.0
    assert vals.episode["gripper_chatter"] == 1 / 4.0  # mean raw position without a model


def test_metrics_import_neither_scipy_signal_nor_ndimage() -> None:
    code = ("import sys, dqaf_tui.analysis.metrics\n"
            "print([m for m in ('scipy.signal', 'scipy.ndimage') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def read_lerobot(path: Path) -> Episode:
    import pyarrow.parquet as pq

    table = pq.read_table(path)

    def column(name: str) -> np.ndarray:
        flat = table.column(name).combine_chunks().flatten().to_numpy()
        return np.asarray(flat, dtype=np.float64).reshape(len(table), -1)

    t = table.column("timestamp").to_numpy().astype(np.float64)
    return Episode(path.stem, path, SourceFormat.LEROBOT, G1, FPS, t,
                   column("observation.state"), column("action"))


@pytest.mark.realdata
def test_every_metric_is_finite_on_the_real_episodes(real_data_dir: Path) -> None:
    files = sorted((real_data_dir / "data").glob("chunk-*/episode_*.parquet"))
    assert len(files) == 12
    idle_windows = 0
    for f in files:
        ep = read_lerobot(f)
        inp = MetricInput.from_episode(ep, MetricConfig())
        windows = [(i, min(i + 75, inp.n)) for i in range(0, inp.n, 75)]
        vals = compute(inp, windows)
        for name in METRICS:
            v = vals.episode[name]
            assert v is not None and math.isfinite(v), (f.name, name)
            w = vals.windows[name][:-1]
            if name == "ldlj":  # not judged where the arms are still (registry rule):
                static = vals.evidence["static_fraction"].arrays  # idle ends hold
                held = static["still"] | ~static["active"]
                still = np.array([held[a:b].mean() >= STILL_FOR_SMOOTHNESS
                                  for a, b in windows[:-1]])
                assert np.isfinite(w[~still]).all() and np.isnan(w[still]).all(), f.name
                idle = np.array([(~static["active"][a:b]).mean() >= STILL_FOR_SMOOTHNESS
                                 for a, b in windows[:-1]])
                assert np.isnan(w[idle]).all(), f"{f.name}: an idle end judged as jerky"
                idle_windows += int(idle.sum())
            else:
                assert np.isfinite(w).all(), (f.name, name)
        # Clean demonstrations: no limit contact, one grasp and release or so of
        # the right hand (the left never moves), idle ends and short pauses only.
        assert vals.episode["action_saturation"] == 0.0
        assert 0.05 < vals.episode["gripper_chatter"] < 0.35
        assert vals.evidence["gripper_chatter"].arrays["state_left_hand"].max() == 0
        assert vals.episode["static_fraction"] == 0.0
    assert idle_windows >= 1, "the real takes' idle lead-ins fill whole windows"


def test_registration_checks_what_the_program_reads_from_a_metric() -> None:
    from dataclasses import replace as dc_replace
    from types import SimpleNamespace

    from dqaf_tui.analysis.metrics import _checked, texts_of

    good = METRICS["ldlj"]
    fields = {k: getattr(good, k) for k in (
        "name", "unit", "default_threshold", "threshold_floor", "spread_floor",
        "median_margin", "texts", "weight")}
    assert _checked(SimpleNamespace(**fields))      # a complete metric registers
    for bad in ({"texts": dc_replace(good.texts, short="a label too long")},
                {"texts": dc_replace(good.texts, alert="")},
                {"weight": 0.0},
                {"threshold_floor": {"episode": 1.0}},
                {"unit": ""}):
        with pytest.raises(ValueError):
            _checked(SimpleNamespace(**{**fields, **bad}))
    with pytest.raises(ValueError):
        _checked(good, good)                          # names are unique
    # every kind of evidence has its words, metric or not
    for kind in (*METRICS, "backtracking", "stall", "incomplete", "idle_lead_out"):
        t = texts_of(kind)
        assert 0 < len(t.short) <= 10 and t.alert and t.keywords
    assert texts_of("static_fraction").alert == "the arms stopped moving"
    assert texts_of("some_new_kind").short == "some new k"
