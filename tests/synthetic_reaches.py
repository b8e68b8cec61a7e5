"""Synthetic reaches with known timing, for the progress and anomaly tests.

Minimum-jerk reaches of the 7 right-arm joints between joint-space waypoints (rest ->
at the can -> grasped -> lifted -> put down elsewhere -> retracted), one phase per plan
step, so the true progress at every instant is known.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile
from dqaf_tui.task import Reference, ReferenceFrame, Task

PROFILE = get_profile("g1_inspire")
FPS = 30.0
PLAN = ["Reach the can with the right hand", "Grasp the can", "Lift the can",
        "Put the can back down", "Release it and retract the arm"]
WAYPOINTS = np.array([
    [-0.2, -0.2, 0.0, 1.0, 0.0, 0.0, 0.0],      # rest
    [-0.9, -0.5, 0.3, 0.4, 0.3, -0.3, 0.2],     # hand at the can
    [-1.0, -0.45, 0.35, 0.35, 0.6, -0.4, 0.5],  # grasped
    [-1.4, -0.3, 0.1, 0.7, 0.4, -0.1, 0.3],     # lifted
    [-0.8, -0.9, -0.4, 0.6, -0.2, 0.3, -0.3],   # put down elsewhere
    [-0.4, -0.1, -0.2, 0.9, 0.1, 0.2, -0.1],    # retracted
])
PHASES = np.array([3.0, 2.0, 3.0, 3.0, 3.0])     # seconds per plan step in the reference
STARTS = np.r_[0.0, np.cumsum(PHASES)[:-1]]      # 0, 3, 5, 8, 11


def min_jerk(a: np.ndarray, b: np.ndarray, seconds: float) -> np.ndarray:
    """Samples of ``a + (b - a)(10 s^3 - 15 s^4 + 6 s^5)`` at FPS, end excluded."""
    s = np.linspace(0.0, 1.0, max(1, round(seconds * FPS)), endpoint=False)[:, None]
    return a + (b - a) * (10 * s**3 - 15 * s**4 + 6 * s**5)


def right_arm(order: list[int], seconds: list[float], hold_end: float = 0.5) -> np.ndarray:
    """Right-arm joint path through ``WAYPOINTS[order]``, one reach per duration."""
    parts = [min_jerk(WAYPOINTS[a], WAYPOINTS[b], d)
             for a, b, d in zip(order[:-1], order[1:], seconds, strict=True)]
    parts.append(np.repeat(WAYPOINTS[order[-1]][None], round(hold_end * FPS), axis=0))
    return np.concatenate(parts)


def make_episode(right: np.ndarray, seed: int = 0, eid: str = "synthetic",
                 left: np.ndarray | None = None) -> Episode:
    """A g1_inspire episode: the given right arm, a still left arm, open hands, noise."""
    rng = np.random.default_rng(seed)
    n = len(right)
    x = np.zeros((n, PROFILE.dim))
    x[:, 7:14] = right + rng.normal(0.0, 0.003, right.shape)
    x[:, 0:7] = (np.array([-0.2, 0.2, 0.0, 1.0, 0.0, 0.0, 0.0]) if left is None else left) + \
        rng.normal(0.0, 0.003, (n, 7))
    x[:, 14:26] = 1.0
    return Episode(id=eid, path=Path(eid), source_format=SourceFormat.UNITREE_JSON,
                   robot=PROFILE, fps=FPS, t=np.arange(n) / FPS, state=x, command=x.copy())


def reference_task(plan: list[str] | None = None, frames: bool = True) -> Task:
    """The 5-step task with reference frames at the reference's phase starts."""
    plan = PLAN if plan is None else plan
    refs = [ReferenceFrame(t=float(s), subtask=k + 1, caption=plan[k])
            for k, s in enumerate(STARTS)] if frames and plan else []
    return Task(name="synthetic", plan=plan, reference=Reference(frames=refs),
                description="Pick up the can on the table.")


def reference() -> Episode:
    return make_episode(right_arm([0, 1, 2, 3, 4, 5], list(PHASES)), seed=1, eid="reference")


def warped(factor: float, seed: int = 2) -> Episode:
    """The reference motion, every phase ``factor`` times as long."""
    return make_episode(right_arm([0, 1, 2, 3, 4, 5], list(PHASES * factor)), seed=seed,
                        eid=f"warped_{factor}")


def backtracked() -> Episode:
    """After phase 3 (lifted, 8 s) back to the can (8-10.5 s), then phases 2-5 again."""
    return make_episode(right_arm([0, 1, 2, 3, 1, 2, 3, 4, 5],
                                  [*PHASES[:3], 2.5, *PHASES[1:]]), seed=3, eid="backtracked")


def incomplete() -> Episode:
    """Stops after phase 3 (lifted, 8 s of 14)."""
    return make_episode(right_arm([0, 1, 2, 3], list(PHASES[:3])), seed=4, eid="incomplete")


def stalled(hold: float = 6.0, at: float = 8.0) -> Episode:
    """The reference motion holding still for ``hold`` s from ``at`` s."""
    r = right_arm([0, 1, 2, 3, 4, 5], list(PHASES))
    k = round(at * FPS)
    r = np.concatenate([r[:k], np.repeat(r[k:k + 1], round(hold * FPS), axis=0), r[k:]])
    return make_episode(r, seed=5, eid="stalled")
