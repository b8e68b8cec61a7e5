"""Idle ends and hesitations: the active part, lead-in/out evidence, trim, the shortest
hesitation, and LDLJ kept for a tremor in place."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dqaf_tui.analysis.calibration import calibrate_episodes, min_run_from
from dqaf_tui.analysis.metrics import METRICS, MetricConfig, MetricInput, compute
from dqaf_tui.analysis.metrics.idle_ends import active_part, runs
from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.analysis.telemetry import measure
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile
from dqaf_tui.task import MetricThreshold, Task, Thresholds

G1 = get_profile("g1_inspire")
FPS = 30.0
POSE = np.array([-0.7, 0.3, 0.0, 0.9, 0.0, 0.0, 0.0, -0.5, -0.3, 0.0, 1.0, 0.0, 0.0, 0.0])
STATIC = METRICS["static_fraction"]


def episode(arms: np.ndarray, ident: str = "e") -> Episode:
    cmd = np.ones((len(arms), G1.dim))
    cmd[:, :14] = arms
    return Episode(ident, Path(ident), SourceFormat.LEROBOT, G1, FPS,
                   np.arange(len(arms)) / FPS, cmd.copy(), cmd)


def drift(n: int, seed: int = 0, step: float = 1e-3) -> np.ndarray:
    """A held pose's tracking drift: a random walk tied back to 0 at the end."""
    w = np.cumsum(np.random.default_rng(seed).normal(0, step, (n, 14)), axis=0)
    return w - np.linspace(0, 1, n)[:, None] * w[-1]


def take(segments: list[tuple[str, float]], seed: int = 0) -> np.ndarray:
    """Arm commands from ``("hold", s)`` and ``("reach", s)`` pieces: a reach moves the
    right shoulder pitch by 0.8 rad (minimum jerk) away or back."""
    out, pose, away = [], POSE.copy(), False
    for k, (kind, s) in enumerate(segments):
        n = round(s * FPS)
        if kind == "hold":
            out.append(pose + drift(n, seed + k))
            continue
        u = np.linspace(0, 1, n)[:, None]
        shape = u**3 * (10 - 15 * u + 6 * u**2)
        delta = np.zeros(14)
        delta[7] = -0.8 if not away else 0.8
        out.append(pose + shape * delta)
        pose, away = pose + delta, not away
    return np.concatenate(out)


def static_of(arms: np.ndarray, config: MetricConfig | None = None):
    inp = MetricInput.from_episode(episode(arms), config)
    ev = STATIC.steps(inp)
    return inp, ev


def test_runs_are_the_true_stretches() -> None:
    assert runs(np.array([0, 1, 1, 0, 1], bool)).tolist() == [[1, 3], [4, 5]]
    assert runs(np.zeros(4, bool)).shape == (0, 2)
    assert runs(np.ones(3, bool)).tolist() == [[0, 3]]


def test_lead_in_and_lead_out_are_idle_ends_not_hesitation() -> None:
    arms = take([("hold", 3.0), ("reach", 2.0), ("reach", 2.0), ("hold", 4.0)])
    inp, ev = static_of(arms)
    assert ev.scalars["moved"] == 1.0
    # the reach's first and last half second crawl below the speed threshold
    assert 3.0 <= ev.scalars["lead_in_s"] <= 3.6
    assert 4.0 <= ev.scalars["lead_out_s"] <= 4.6
    assert not ev.arrays["static"].any()          # no hesitation at all
    assert ev.arrays["still"][:80].all()          # though the arms were still
    assert STATIC.window(inp, ev, 0, inp.n) == 0.0


def test_a_pause_inside_the_task_is_a_hesitation_only_past_the_minimum() -> None:
    short = take([("reach", 2.0), ("hold", 0.6), ("reach", 2.0), ("hold", 0.2)])
    inp, ev = static_of(short)
    assert not ev.arrays["static"].any()           # a grasp-settle pause is normal
    assert 0.5 < ev.scalars["longest_still_s"] < 1.5
    long = take([("reach", 2.0), ("hold", 3.0), ("reach", 2.0), ("hold", 0.2)])
    inp, ev = static_of(long)
    hes = runs(ev.arrays["static"])
    assert len(hes) == 1 and 2.5 <= (hes[0, 1] - hes[0, 0]) / FPS <= 3.6
    # over the episode: the share of the active part
    active = ev.scalars["active_stop"] - ev.scalars["active_start"]
    assert STATIC.window(inp, ev, 0, inp.n) == pytest.approx(
        ev.arrays["static"].sum() / active)
    # a longer shortest hesitation (calibrated) no longer counts it
    inp, ev = static_of(long, MetricConfig(static_min_run_s=4.0))
    assert not ev.arrays["static"].any()


def test_an_episode_that_never_moves_is_all_hesitation() -> None:
    inp, ev = static_of(POSE + drift(300))
    assert ev.scalars["moved"] == 0.0
    assert ev.scalars["lead_in_s"] == 0.0 and ev.scalars["lead_out_s"] == 0.0
    assert STATIC.window(inp, ev, 0, inp.n) == 1.0


def test_a_twitch_in_the_lead_in_stays_part_of_it() -> None:
    twitch = take([("hold", 2.0)])
    twitch[30:40, 7] += 0.03 * np.sin(np.linspace(0, np.pi, 10))   # 0.03 rad, back
    arms = np.concatenate([twitch, take([("reach", 2.0), ("hold", 1.0)])[:, :] +
                           (twitch[-1] - POSE)])
    _, ev = static_of(arms)
    assert ev.scalars["lead_in_s"] >= 1.9


def test_a_hand_motion_counts_as_deliberate() -> None:
    arms = take([("hold", 2.0), ("reach", 2.0), ("hold", 3.0)])
    ep = episode(arms)
    right = G1.slices()[list(G1.slices())[-1]]
    ep.command[150:, right] = 0.0        # the hand closes 1 s into the final hold
    ep.state[:] = ep.command
    part = active_part(MetricInput.from_episode(ep).arm_cmd,
                       MetricInput.from_episode(ep).hands,
                       STATIC.steps(MetricInput.from_episode(ep)).arrays["still"])
    assert part.stop >= 150            # the lead-out starts after the hand moved


def test_report_has_idle_evidence_trim_and_no_error_for_them() -> None:
    arms = take([("hold", 2.5), ("reach", 2.0), ("hold", 0.4), ("reach", 2.0), ("hold", 3.5)])
    lenient = {"ldlj": MetricThreshold(threshold=40.0, spread=1.0)}  # synthetic reaches
    task = Task(name="t", thresholds=Thresholds(source="manual", episode=lenient,
                                                segment=lenient))
    a = assess(episode(arms), task)
    idle = {e.metric: e for e in a.evidence if e.status == "info"}
    assert set(idle) == {"idle_lead_in", "idle_lead_out"}
    assert idle["idle_lead_in"].t_start == 0.0
    assert idle["idle_lead_out"].t_end == pytest.approx(a.episode.duration_s, abs=1e-3)
    assert not [e for e in a.evidence if e.metric in ("static_fraction", "stall")]
    assert a.errors.major == 0
    assert a.trim is not None
    assert a.trim.lead_in_s == pytest.approx(idle["idle_lead_in"].value)
    assert a.trim.cut_start_s == pytest.approx(max(0.0, a.trim.lead_in_s - 0.3), abs=1e-3)
    assert a.trim.cut_end_s == pytest.approx(max(0.0, a.trim.lead_out_s - 0.3), abs=1e-3)
    # a 3.5 s lead-out: one minor coaching line after the positive summary, no redo
    assert a.feedback[0].evidence == []
    assert "trimmed" in a.feedback[0].what
    (coach,) = [f for f in a.feedback if f.evidence]
    assert coach.severity == "minor" and "Stop the recording" in coach.change


def test_a_stall_in_the_task_is_still_major() -> None:
    arms = take([("hold", 1.0), ("reach", 2.5), ("hold", 6.0), ("reach", 2.5), ("hold", 1.0)])
    a = assess(episode(arms), Task(name="t"))
    majors = [e for e in a.evidence if e.metric == "static_fraction" and e.severity == "major"]
    assert majors
    overlap = min(majors[0].t_end, 9.5) - max(majors[0].t_start, 3.5)   # the 6 s hold
    assert overlap >= 4.0


def test_calibration_takes_the_experts_longest_pause_as_the_shortest_hesitation() -> None:
    experts = [episode(take([("reach", 2.0), ("hold", p), ("reach", 2.0)], seed=k), f"x{k}")
               for k, p in enumerate((0.4, 0.6, 1.8, 0.5, 0.7))]
    meas = [measure(e) for e in experts]
    assert min_run_from(meas) == pytest.approx(1.8, abs=0.45)     # the 1.8 s pause
    th = calibrate_episodes(experts, [e.id for e in experts])
    assert th.static_min_run_s == min_run_from(meas)
    # measured with it, the experts have no hesitation: their P95 says nothing
    assert th.segment["static_fraction"].threshold == STATIC.threshold_floor["segment"]
    assert any(f.startswith("static_fraction.segment: ") for f in th.floored)
    smooth = [episode(take([("reach", 2.0), ("hold", 0.3), ("reach", 2.0)], seed=k), f"s{k}")
              for k in range(5)]
    assert min_run_from([measure(e) for e in smooth]) == 1.0      # never below 1 s
    # a 10 s pause is never the norm: the bound keeps a stall a stall
    slow = [episode(take([("reach", 2.0), ("hold", 10.0), ("reach", 2.0)]), "z")]
    assert min_run_from([measure(e) for e in slow]) == 2.5


def tremor_in_place(amplitude: float) -> np.ndarray:
    """Reach, hold 3 s (trembling at 5 Hz with ``amplitude`` rad), reach back; the
    whole take carries the recorder's tracking noise (real G1: ~0.001 rad per step),
    as the jerk of any real motion does."""
    arms = take([("reach", 2.5), ("hold", 3.0), ("reach", 2.5), ("hold", 0.3)])
    arms += np.random.default_rng(3).normal(0.0, 1e-3, arms.shape)
    t = np.arange(len(arms)) / FPS
    held = (t >= 2.6) & (t < 5.4)
    for j in (7, 10, 12):
        arms[held, j] += amplitude * np.sin(2 * np.pi * 5.0 * t[held] + j)
    return arms


def test_tremor_in_place_is_judged_as_jerk_a_held_pose_is_not() -> None:
    windows = [(90, 150), (0, 75)]             # 3-5 s: inside the hold; the first reach
    shaking = compute(MetricInput.from_episode(episode(tremor_in_place(0.02))), windows)
    assert shaking.evidence["static_fraction"].arrays["still"][90:150].mean() > 0.8
    assert np.isfinite(shaking.windows["ldlj"][0])
    assert any("oscillated" in n for n in shaking.notes)
    holding = compute(MetricInput.from_episode(episode(tremor_in_place(0.0))), windows)
    assert np.isnan(holding.windows["ldlj"][0])
    assert shaking.windows["ldlj"][0] > 0.5 + shaking.windows["ldlj"][1]  # jerkier
