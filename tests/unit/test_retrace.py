"""The reference-free retrace detector (``analysis/retrace.py``) and its test injectors.

Synthetic arm trajectories (30 Hz, the 14 G1 arm joints): a minimum-jerk reach followed
by its way back and its redo is found where it was put, at every speed pair; motions
that only go back (reach then retract, lift then put down), holding still with drift, a
5 Hz tremor and a fast shake are not. The cost is scale-free and NaN columns are
ignored. On the 12 real G1 Inspire pick episodes (``realdata``): none of the clean
episodes has a retrace, and retraces injected with ``defects_real.retrace`` at two
places of each, at three speed pairs, are found in their window. Run with ``-s`` to see
the numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from defects_real import TIMING_INJECTORS, cut, retrace

from dqaf_tui.analysis.retrace import Retrace, RetraceConfig, find_retraces
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import ARMS, BodyPart, get_profile
from dqaf_tui.sources.lerobot import read_lerobot_dataset

FPS = 30.0
HOME = np.array([0.3, 0.2, 0.0, 0.9, 0.0, 0.0, 0.0] * 2)
#: Pre-grasp pose: the right arm (columns 7-13) reaches forward, 0.86 rad in norm.
GRASP = HOME + np.r_[np.zeros(7), -0.5, -0.3, 0.2, -0.6, 0.0, 0.1, 0.0]
LIFTED = GRASP + np.r_[np.zeros(7), -0.25, 0.0, 0.0, 0.15, 0.0, -0.1, 0.0]
SPEED_PAIRS = [(0.7, 1.3), (1.3, 0.7), (1.0, 1.0)]


def min_jerk(a: np.ndarray, b: np.ndarray, seconds: float) -> np.ndarray:
    """Samples 1..n of a minimum-jerk move from ``a`` to ``b`` (ends exactly at ``b``)."""
    n = round(seconds * FPS)
    s = np.arange(1, n + 1) / n
    return a + (b - a) * (s**3 * (10 - 15 * s + 6 * s**2))[:, None]


def hold(p: np.ndarray, seconds: float) -> np.ndarray:
    return np.repeat(p[None], round(seconds * FPS), axis=0)


def wobble(n: int, amplitude: float, rng: np.random.Generator) -> np.ndarray:
    """1-2 Hz random-phase wobble per joint, tapered to 0 at both ends over 0.3 s."""
    t = np.arange(n) / FPS
    f, phase = rng.uniform(1, 2, (2, 14)), rng.uniform(0, 2 * np.pi, (2, 14))
    wave = np.sin(2 * np.pi * f[None] * t[:, None, None] + phase[None]).mean(axis=1)
    ramp = np.clip(np.minimum(t, t[-1] - t) / 0.3, 0, 1)
    return amplitude * wave * (0.5 - 0.5 * np.cos(np.pi * ramp))[:, None]


def with_drift(x: np.ndarray, seed: int = 0) -> np.ndarray:
    """The idle G1 command's drift: a random walk of 0.001 rad per joint per step."""
    rng = np.random.default_rng(seed)
    return x + np.cumsum(rng.normal(0.0, 0.001, x.shape), axis=0)


def times(x: np.ndarray) -> np.ndarray:
    return np.arange(len(x)) / FPS


def retrace_trajectory(speed_back: float, speed_forward: float, scale: float = 1.0,
                       seed: int = 0) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Hold 1 s, reach HOME -> GRASP in 2.5 s, go back to HOME at ``speed_back`` and
    reach again at ``speed_forward`` (0.015 rad wobble), then lift. Returns the
    trajectory and the true (turn back, turn forward, end of redo) times."""
    rng = np.random.default_rng(seed)
    home, grasp, lifted = HOME, HOME + scale * (GRASP - HOME), HOME + scale * (LIFTED - HOME)
    inserted = np.vstack([min_jerk(grasp, home, 2.5 / speed_back),
                          min_jerk(home, grasp, 2.5 / speed_forward)])
    inserted += scale * wobble(len(inserted), 0.015, rng)
    x = np.vstack([hold(home, 1.0), min_jerk(home, grasp, 2.5), inserted, hold(grasp, 0.7),
                   min_jerk(grasp, lifted, 1.0), hold(lifted, 1.5)])
    t0 = 3.5 - 1 / FPS          # the last sample of the reach
    truth = (t0, t0 + 2.5 / speed_back, t0 + 2.5 / speed_back + 2.5 / speed_forward)
    return with_drift(x, seed), truth


def pick_trajectory(grasp_hold: float, release_hold: float) -> np.ndarray:
    """Reach, grasp, lift, put down, release, retract: every reverse pass is never
    followed by the same motion forward again."""
    return with_drift(np.vstack([
        hold(HOME, 1.0), min_jerk(HOME, GRASP, 2.0), hold(GRASP, grasp_hold),
        min_jerk(GRASP, LIFTED, 1.0), hold(LIFTED, 0.5), min_jerk(LIFTED, GRASP, 1.0),
        hold(GRASP, release_hold), min_jerk(GRASP, HOME, 2.0), hold(HOME, 1.5)]))


def overlaps(r: Retrace, start: float, end: float) -> bool:
    return r.t_start < end and start < r.t_end


# --------------------------------------------------------------------------- synthetic


@pytest.mark.parametrize(("speed_back", "speed_forward"), SPEED_PAIRS)
def test_synthetic_retrace_found_where_it_was_put(speed_back: float,
                                                  speed_forward: float) -> None:
    x, (turn_back, turn_forward, end) = retrace_trajectory(speed_back, speed_forward)
    found = find_retraces(times(x), x)
    assert len(found) == 1, found
    r = found[0]
    assert overlaps(r, turn_back, end)
    assert abs(r.t_start - turn_back) <= 0.3
    assert abs(r.t_turn - turn_forward) <= 0.5
    assert abs(r.t_end - end) <= 0.5
    assert abs(r.back_s - 2.5) <= 0.3
    assert abs(r.speed_back - speed_back) <= 0.1
    assert abs(r.speed_forward - speed_forward) <= 0.1
    assert r.distance == pytest.approx(np.linalg.norm(GRASP - HOME), rel=0.1)
    assert r.cost < 0.15
    assert "went back" in r.detail and "redid" in r.detail


@pytest.mark.parametrize("grasp_hold", [0.3, 1.0, 3.0])
@pytest.mark.parametrize("release_hold", [0.3, 1.0, 3.0])
def test_pick_without_redo_gives_nothing(grasp_hold: float, release_hold: float) -> None:
    x = pick_trajectory(grasp_hold, release_hold)
    assert find_retraces(times(x), x) == []


def test_holding_still_with_drift_gives_nothing() -> None:
    for seed in range(5):
        x = with_drift(hold(HOME, 20.0), seed)
        assert find_retraces(times(x), x) == []


def test_tremor_gives_nothing() -> None:
    """A 5 Hz, 0.02 rad tremor on every arm joint, holding still and during a pick."""
    still = hold(HOME, 15.0)
    pick = pick_trajectory(1.0, 1.0)
    for x in (still, pick):
        tremor = 0.02 * np.sin(2 * np.pi * 5.0 * times(x) + np.arange(14)[:, None]).T
        y = with_drift(x + tremor, seed=3)
        assert find_retraces(times(y), y) == []


@pytest.mark.parametrize("freq", [1.5, 3.0])
def test_fast_shake_gives_nothing(freq: float) -> None:
    """Shaking in place (0.3 rad in norm) revisits poses, but it is one motion repeated,
    not a motion undone and redone: its winding is above ``max_winding``."""
    t = np.arange(round(15 * FPS)) / FPS
    direction = (GRASP - HOME) / np.linalg.norm(GRASP - HOME)
    x = with_drift(HOME + 0.3 * np.sin(2 * np.pi * freq * t)[:, None] * direction)
    assert find_retraces(t, x) == []


def test_cost_is_scale_free_and_noise_is_floored() -> None:
    """The same retrace at 0.3x the size has the same window and cost; at 0.1x (0.086
    rad) the arm moved less than ``min_distance``: nothing."""
    big, _ = retrace_trajectory(0.8, 1.2)
    small = HOME + 0.3 * (big - HOME)
    tiny = HOME + 0.1 * (big - HOME)
    a, b = find_retraces(times(big), big), find_retraces(times(small), small)
    assert len(a) == len(b) == 1
    assert (a[0].t_start, a[0].t_turn, a[0].t_end) == (b[0].t_start, b[0].t_turn, b[0].t_end)
    assert b[0].cost == pytest.approx(a[0].cost, abs=1e-3)
    assert b[0].distance == pytest.approx(0.3 * a[0].distance, rel=1e-3)
    assert find_retraces(times(tiny), tiny) == []


def test_nan_columns_and_short_input() -> None:
    x, _ = retrace_trajectory(1.0, 1.0)
    t = times(x)
    reference = find_retraces(t, x)
    with_nan = np.hstack([x[:, :3], np.full((len(x), 1), np.nan), x[:, 3:]])
    assert find_retraces(t, with_nan) == reference
    late = x.copy()
    late[:10, 0] = np.nan                          # a column that starts late: held back
    assert len(find_retraces(t, late)) == 1
    assert find_retraces(t, np.full_like(x, np.nan)) == []
    assert find_retraces(t[:59], x[:59]) == []      # under 2 s
    assert find_retraces(t[:0], x[:0]) == []
    with pytest.raises(ValueError):
        RetraceConfig(min_speed=1.2)


# --------------------------------------------------------------------------- injectors


def synthetic_episode() -> Episode:
    robot = get_profile("g1_inspire")
    x = pick_trajectory(1.0, 1.0)
    cmd = np.zeros((len(x), robot.dim))
    cmd[:, robot.columns(ARMS)] = x
    sl = robot.slices()[BodyPart.RIGHT_HAND]
    cmd[:, sl] = np.linspace(0.0, 1.0, len(x))[:, None]        # hand closing throughout
    state = cmd + 0.001
    return Episode("synthetic", Path("synthetic"), SourceFormat.LEROBOT, robot, FPS,
                   times(x), state, cmd)


def test_retrace_injector() -> None:
    ep = synthetic_episode()
    inj = retrace(ep, 3.0, back_s=2.0, speed_back=0.8, speed_forward=1.25, wobble=0.0)
    out = inj.episode
    i0 = round(3.0 * FPS)
    n_back, n_fwd = round(2.0 / 0.8 * FPS), round(2.0 / 1.25 * FPS)
    assert out.n_frames == ep.n_frames + n_back + n_fwd
    assert inj.metric == "backtracking" and out.frames == {}
    assert inj.t_start == pytest.approx(3.0) and inj.t_end == pytest.approx(
        (i0 + n_back + n_fwd) / FPS)
    arms = ep.robot.columns(ARMS)
    # the way back revisits the past in reverse, the redo ends where the turn was
    mid = i0 + n_back // 2
    src = 3.0 - 0.8 * (mid - i0) / FPS
    expect = [np.interp(src, ep.t, ep.command[:, j]) for j in arms]
    np.testing.assert_allclose(out.command[mid, arms], expect, atol=1e-9)
    np.testing.assert_allclose(out.command[i0 + n_back, arms], ep.command[i0 - 60, arms],
                               atol=1e-9)
    np.testing.assert_allclose(out.command[i0 + n_back + n_fwd, arms], ep.command[i0, arms],
                               atol=1e-9)
    np.testing.assert_allclose(out.command[i0 + n_back + n_fwd + 1:], ep.command[i0 + 1:])
    hand = ep.robot.slices()[BodyPart.RIGHT_HAND]
    np.testing.assert_allclose(out.command[i0:i0 + n_back + n_fwd + 1, hand],
                               np.repeat(ep.command[i0:i0 + 1, hand], n_back + n_fwd + 1, 0))
    np.testing.assert_allclose(out.state - out.command, 0.001, atol=1e-9)
    wobbly = retrace(ep, 3.0, back_s=2.0, speed_back=0.8, speed_forward=1.25, wobble=0.015,
                     seed=1).episode
    diff = wobbly.command[:, arms] - out.command[:, arms]
    assert 0.003 < np.abs(diff).max() <= 0.015 + 1e-9
    with pytest.raises(ValueError):
        retrace(ep, 1.0, back_s=2.0)


def test_cut_injector() -> None:
    ep = synthetic_episode()
    inj = cut(ep, 0.4)
    at = 0.4 * ep.duration
    assert inj.metric == "incomplete"
    assert inj.episode.n_frames == int(np.sum(ep.t < at))
    assert (inj.t_start, inj.t_end) == pytest.approx((at - 2.5, at))
    np.testing.assert_array_equal(inj.episode.command, ep.command[:inj.episode.n_frames])
    assert set(TIMING_INJECTORS) == {"retrace", "cut"}


# --------------------------------------------------------------------------- real data

MOVED = 0.2        # rad: "the arm actually moved" in the back_s before an injection
BACK_S = 2.25
FRACTIONS = (0.35, 0.6)
RECALL_FLOOR = 0.9


@pytest.fixture(scope="module")
def real_episodes(real_data_dir: Path) -> list[Episode]:
    episodes = list(read_lerobot_dataset(real_data_dir, robot_hint="g1_inspire"))
    assert len(episodes) == 12
    return episodes


def injection_time(ep: Episode, fraction: float) -> float:
    """The sample time nearest ``fraction`` of the duration at which the arm command had
    moved at least ``MOVED`` rad away (norm over the arm joints) within the previous
    ``BACK_S`` seconds: a retrace of a real motion, not of a still pose."""
    t = ep.t - ep.t[0]
    x = ep.arms("command")
    w = round(BACK_S * ep.fps)
    idx = np.arange(w, ep.n_frames - 1)
    reach = np.array([np.linalg.norm(x[i - w:i] - x[i], axis=1).max() for i in idx])
    ok = idx[reach >= MOVED]
    assert len(ok), f"{ep.id}: the arm never moves {MOVED} rad in {BACK_S} s"
    return float(t[ok[np.argmin(np.abs(t[ok] - fraction * ep.duration))]])


@pytest.mark.realdata
def test_clean_real_episodes_have_no_retrace(real_episodes: list[Episode]) -> None:
    loose = RetraceConfig(max_cost=5.0)
    alarms = 0
    print("\nclean real episodes: retraces found / lowest cost of any candidate")
    for ep in real_episodes:
        row = []
        for kind in ("command", "state"):
            found = find_retraces(ep.t, ep.arms(kind))
            alarms += len(found)
            closest = min((r.cost for r in find_retraces(ep.t, ep.arms(kind), loose)),
                          default=float("nan"))
            row.append(f"{kind} {len(found)} / {closest:.2f}")
        print(f"  {ep.id} ({ep.duration:5.1f} s): " + ", ".join(row))
    assert alarms == 0


@pytest.mark.realdata
def test_injected_real_retraces_found(real_episodes: list[Episode]) -> None:
    cases = found = extra = 0
    costs: list[float] = []
    print(f"\nretraces injected ({BACK_S} s back, wobble 0.015 rad): found "
          "(cost, turn error s) per speed pair")
    for n, ep in enumerate(real_episodes):
        for fraction in FRACTIONS:
            at = injection_time(ep, fraction)
            cells = []
            for k, (sb, sf) in enumerate(SPEED_PAIRS):
                inj = retrace(ep, at, back_s=BACK_S, speed_back=sb, speed_forward=sf,
                              seed=100 * n + 10 * k + round(10 * fraction))
                out = find_retraces(inj.episode.t, inj.episode.arms("command"))
                hit = [r for r in out if overlaps(r, inj.t_start, inj.t_end)]
                extra += len(out) - len(hit)
                cases += 1
                if hit:
                    turn = inj.t_start + BACK_S / sb
                    err = abs(hit[0].t_turn - turn)
                    assert err <= 0.5, (ep.id, at, sb, sf, hit[0])
                    found += 1
                    costs.append(hit[0].cost)
                    cells.append(f"{sb:g}/{sf:g}: yes ({hit[0].cost:.2f}, {err:.2f})")
                else:
                    cells.append(f"{sb:g}/{sf:g}: MISSED")
            print(f"  {ep.id} at {at:5.2f} s: " + "; ".join(cells))
    recall = found / cases
    print(f"  found {found} of {cases} ({recall:.0%}); cost median "
          f"{np.median(costs):.2f}, max {max(costs):.2f}; detections elsewhere: {extra}")
    assert recall >= RECALL_FLOOR
    assert extra == 0
