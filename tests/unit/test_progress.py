"""Kinematic progress on synthetic reaches with known timing, and on the real G1 data.

Synthetic episodes: minimum-jerk reaches of the 7 right-arm joints between joint-space
waypoints (rest -> at the can -> grasped -> lifted -> put down elsewhere -> retracted),
one phase per plan step, so the true progress at every instant is known. The builders
live in ``tests/synthetic_reaches.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synthetic_reaches import (
    FPS,
    PHASES,
    PLAN,
    PROFILE,
    STARTS,
    backtracked,
    incomplete,
    reference,
    reference_task,
    stalled,
    warped,
)

from dqaf_tui.analysis.anomalies import trace_anomalies
from dqaf_tui.analysis.backends import update_times
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import BodyPart
from dqaf_tui.task import Reference, ReferenceFrame, Task


def true_progress(t_ref: float) -> float:
    """Progress of the synthetic plan at reference time ``t_ref``."""
    i = int(np.searchsorted(STARTS, t_ref, side="right")) - 1
    return 20.0 * (i + min(1.0, (t_ref - STARTS[i]) / PHASES[i]))


def progress_at(backend: KinematicProgress, ep: Episode, task: Task,
                times: list[float]) -> np.ndarray:
    return np.array([u.progress for u in backend.trace(ep, task, times)])


@pytest.fixture(scope="module")
def task() -> Task:
    return reference_task()


@pytest.fixture(scope="module")
def backend(task: Task) -> KinematicProgress:
    return KinematicProgress([reference()], task)


@pytest.mark.parametrize("factor", [0.6, 0.8, 1.25, 1.6])
def test_time_warped_copy_follows_the_reference_time(backend: KinematicProgress, task: Task,
                                                     factor: float) -> None:
    ep = warped(factor)
    times = [*np.arange(0.5, ep.duration, 0.5), ep.duration]
    p = progress_at(backend, ep, task, times)
    truth = np.array([true_progress(min(t / factor, 14.0)) for t in times])
    assert p[0] < 10.0
    assert np.max(np.abs(p - truth)) < 12.0
    assert np.min(np.diff(p)) > -3.0          # no regression where there is none
    last = backend.update(ep, task, ep.duration)
    assert last.subtask == 5 and last.progress >= 95.0
    assert last.source == "kinematic" and not last.anomaly


def largest_fall(p: np.ndarray) -> float:
    """``max_{a < b} p[a] - p[b]``: how far the values ever went back down."""
    return float(np.max(np.maximum.accumulate(p) - p)) if len(p) else 0.0


def test_backtracking_makes_progress_go_down(backend: KinematicProgress, task: Task) -> None:
    ep = backtracked()                         # back 8-10.5 s, redone 10.5-15.5 s
    times = np.arange(0.5, ep.duration, 0.5)
    rows = backend.trace(ep, task, list(times))
    p = np.array([u.progress for u in rows])
    window = (times >= 8.0) & (times <= 15.5)
    assert largest_fall(p[window]) > 15.0      # down, not forced monotone
    assert largest_fall(p[~window]) < 3.0      # and only there
    subtasks = np.array([u.subtask for u in rows])
    assert np.any(np.diff(subtasks[window]) < 0)
    assert p[-1] > 90.0                        # finished after redoing


def test_incomplete_copy_ends_mid_plan(backend: KinematicProgress, task: Task) -> None:
    ep = incomplete()
    last = backend.update(ep, task, ep.duration)
    assert 50.0 <= last.progress <= 70.0 and last.subtask in (3, 4)


def test_stall_keeps_progress_flat(backend: KinematicProgress, task: Task) -> None:
    ep = stalled()
    p = progress_at(backend, ep, task, list(np.arange(8.5, 14.01, 0.5)))
    assert np.ptp(p) < 3.0
    assert backend.update(ep, task, ep.duration).progress >= 95.0


@pytest.mark.parametrize("t", [0.4, 1.0, 3.3, 7.5, 9.95, 12.0, 16.0])
def test_update_is_causal(backend: KinematicProgress, task: Task, t: float) -> None:
    ep = backtracked()
    n = int(np.searchsorted(ep.t, t + 1e-9, side="right"))
    cut = Episode(id=ep.id, path=ep.path, source_format=ep.source_format, robot=ep.robot,
                  fps=ep.fps, t=ep.t[:n], state=ep.state[:n], command=ep.command[:n])
    future = ep.state.copy()
    future[n:, 7:14] += 1.0                    # a different future must not matter
    changed = Episode(id=ep.id, path=ep.path, source_format=ep.source_format, robot=ep.robot,
                      fps=ep.fps, t=ep.t, state=future, command=future)
    u = backend.update(ep, task, t)
    assert u == backend.trace(cut, task, [t])[0]
    assert u == backend.trace(ep, task, [t])[0]
    assert u == backend.update(changed, task, t)


def test_without_plan_a_single_step_reads_the_time_fraction() -> None:
    bare = Task(name="bare")
    kp = KinematicProgress([reference()], bare)
    ep = warped(1.0)
    rows = kp.trace(ep, bare, [3.5, 7.0, ep.duration])
    assert all(u.subtask == 1 for u in rows)
    assert "Complete the task" in rows[0].rationale
    assert rows[0].progress == pytest.approx(100 * 3.5 / kp.motion_end, abs=8.0)
    assert rows[-1].progress >= 95.0


def test_plan_without_frames_splits_the_reference_evenly() -> None:
    plain = reference_task(frames=False)
    kp = KinematicProgress([reference()], plain)
    u = kp.update(warped(1.0), plain, 7.0)
    frac = 100 * 7.0 / kp.motion_end
    assert u.progress == pytest.approx(frac, abs=8.0)
    assert u.subtask == int(frac // 20) + 1


@pytest.mark.parametrize("combine", ["median", "best"])
def test_several_references_are_combined(task: Task, combine: str) -> None:
    kp = KinematicProgress([reference(), warped(0.8, seed=11), warped(1.3, seed=12)], task,
                           combine=combine)
    ep = warped(1.1, seed=13)
    times = list(np.arange(1.0, ep.duration, 1.0))
    p = progress_at(kp, ep, task, times)
    truth = np.array([true_progress(t / 1.1) for t in times])
    assert np.max(np.abs(p - truth)) < 12.0
    u = kp.update(ep, task, ep.duration)
    assert u.progress >= 95.0 and f"{combine} of 3 references" in u.rationale


@pytest.mark.parametrize("cells", [None, 400_000])
def test_episodes_traced_together_read_as_each_alone(task: Task, monkeypatch, cells) -> None:
    """Shorter episodes are padded in the shared pass; small ``BATCH_CELLS`` splits it."""
    import dqaf_tui.analysis.progress as progress

    if cells is not None:
        monkeypatch.setattr(progress, "BATCH_CELLS", cells)
    kp = KinematicProgress([reference(), warped(0.8, seed=11), warped(1.3, seed=12)], task)
    eps = [warped(1.6, seed=21), incomplete(), stalled(), backtracked(), warped(0.6, seed=22)]
    times = [list(np.arange(0.5, ep.duration, 0.5)) for ep in eps]
    together = kp.trace_many(eps, task, times)
    assert len({len(ep.t) for ep in eps}) == len(eps)  # all of different lengths
    for ep, ts, got in zip(eps, times, together, strict=True):
        assert got == kp.trace(ep, task, ts)
        assert got[::7] == [kp.update(ep, task, t) for t in ts[::7]]


def test_a_pose_far_from_every_reference_is_an_anomaly(backend: KinematicProgress,
                                                       task: Task) -> None:
    ep = warped(1.0)
    far = ep.state.copy()
    inside = (ep.t >= 6.0) & (ep.t < 9.0)
    far[inside, 7:11] += 1.5                   # shoulder and elbow 1.5 rad off for 3 s
    odd = Episode(id="odd", path=ep.path, source_format=ep.source_format, robot=ep.robot,
                  fps=ep.fps, t=ep.t, state=far, command=far)
    rows = backend.trace(odd, task, [3.0, 5.0, 8.5, 13.0])
    assert [u.anomaly for u in rows] == [False, False, True, False]
    assert "far from every reference" in rows[2].rationale
    assert rows[2].confidence == "low"


def test_rationale_names_the_arm_that_moves(backend: KinematicProgress, task: Task) -> None:
    u = backend.update(warped(1.0), task, 4.0)
    assert u.rationale.startswith("right arm pose matches the reference at")
    assert u.rationale.endswith(PLAN[u.subtask - 1])
    ref = reference()
    swapped = ref.state.copy()
    swapped[:, 0:7], swapped[:, 7:14] = ref.state[:, 7:14], ref.state[:, 0:7]
    lefty = Episode(id="lefty", path=ref.path, source_format=ref.source_format,
                    robot=ref.robot, fps=FPS, t=ref.t, state=swapped, command=swapped)
    assert backend.update(lefty, task, 4.0).rationale.startswith("left arm")


def test_no_reference_is_an_error(task: Task) -> None:
    with pytest.raises(ValueError):
        KinematicProgress([], task)


# --- real G1 Inspire pick episodes ---------------------------------------------------

def load_real(root: Path, index: int) -> Episode:
    """One episode of the LeRobot v2.1 dataset (26 columns: 14 arm joints, 6 + 6 hand)."""
    import pyarrow.parquet as pq

    path = root / "data" / "chunk-000" / f"episode_{index:06d}.parquet"
    table = pq.read_table(path, columns=["observation.state", "action"])
    state = np.stack(table.column("observation.state").to_numpy(zero_copy_only=False))
    action = np.stack(table.column("action").to_numpy(zero_copy_only=False))
    n = len(state)
    return Episode(id=f"episode_{index:06d}", path=path, source_format=SourceFormat.LEROBOT,
                   robot=PROFILE, fps=FPS, t=np.arange(n) / FPS,
                   state=state.astype(np.float64), command=action.astype(np.float64))


def real_task(ref: Episode) -> Task:
    """Captions from the reference's right-hand closure: grasp when the hand closes
    (closure above 0.5 after having been below 0.4), release when it opens again."""
    c = ref.hand_closure(BodyPart.RIGHT_HAND, "state")
    opened = int(np.argmax(c < 0.4))
    grasp = ref.t[opened + int(np.argmax(c[opened:] > 0.5))]
    release = ref.t[int(np.searchsorted(ref.t, grasp)) + int(np.argmax(
        c[int(np.searchsorted(ref.t, grasp)):] < 0.4))]
    starts = [0.0, max(grasp - 1.0, 0.1), grasp + 0.5, 0.5 * (grasp + 0.5 + release), release]
    return Task(name="pick_bottle", plan=PLAN, reference=Reference(frames=[
        ReferenceFrame(t=float(s), subtask=k + 1, caption=PLAN[k])
        for k, s in enumerate(starts)]))


@pytest.mark.realdata
def test_real_episodes_rise_to_a_completed_plan(real_data_dir: Path) -> None:
    """Episode 4 as the only reference (chosen once; with 0, 1, 2, 6 or 9 instead, 9-11
    of the 11 others complete; the least typical, 8, gives 5), the others as queries."""
    eps = [load_real(real_data_dir, i) for i in range(12)]
    ref = eps[4]
    task = real_task(ref)
    kp = KinematicProgress([ref], task)
    complete = 0
    for ep in eps[:4] + eps[5:]:
        rows = kp.trace(ep, task, [0.5, *update_times(ep.duration, 2.5)])
        assert rows[0].progress < 10.0, ep.id
        complete += rows[-1].subtask == 5 and rows[-1].progress >= 90.0
    assert complete >= 9


def replay_middle_backwards(ep: Episode, a: float = 0.3, b: float = 0.6
                            ) -> tuple[Episode, float, float]:
    """Samples 0..b, then back to a, then a..end again; returns the episode and the
    window (s) from the start of the way back to the end of the redo."""
    n = ep.n_frames
    ia, ib = int(a * n), int(b * n)
    idx = np.r_[np.arange(ib), np.arange(ib - 1, ia - 1, -1), np.arange(ia, n)]
    out = Episode(id=ep.id + "_back", path=ep.path, source_format=ep.source_format,
                  robot=ep.robot, fps=ep.fps, t=np.arange(len(idx)) / ep.fps,
                  state=ep.state[idx], command=ep.command[idx])
    return out, ib / ep.fps, (3 * ib - 2 * ia) / ep.fps


@pytest.mark.realdata
@pytest.mark.parametrize("index", [2, 4, 5, 9])
def test_real_episode_replayed_backwards_is_a_backtrack(real_data_dir: Path,
                                                        index: int) -> None:
    """The episode itself is the reference: the replayed stretch is then known exactly
    (aligning unlike real episodes, see the report: the arm paths differ too much)."""
    ep = load_real(real_data_dir, index)
    task = real_task(ep)
    kp = KinematicProgress([ep], task)
    plain = trace_anomalies(kp.trace(ep, task, update_times(ep.duration, 2.5)), 5, ep.duration)
    assert not [e for e in plain if e.metric in ("backtracking", "progress_drop")]
    back, start, end = replay_middle_backwards(ep)
    items = trace_anomalies(kp.trace(back, task, update_times(back.duration, 2.5)), 5,
                            back.duration)
    hits = [e for e in items if e.metric in ("backtracking", "progress_drop")]
    assert hits and all(e.t_start < end and e.t_end > start for e in hits)
