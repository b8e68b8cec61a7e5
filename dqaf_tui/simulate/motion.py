"""Right-arm motion of the table-top task "pick up the can", as minimum-jerk segments.

The operator's intent is a list of :class:`Keyframe` s: joint-space IK targets of the 7
right-arm joints (order of ``robots.py``), the right hand's closure (0 open .. 1
closed) and the plan step being worked on. Each segment between two keyframes is a
minimum-jerk submovement (Flash & Hogan 1985), the shape of a practised human reach:

    x(t) = x0 + (x1 - x0) * (10 s^3 - 15 s^4 + 6 s^5),   s = (t - t0) / T

People do not come to a full stop at every via point: a submovement starts before the
previous one has ended. The trajectory is therefore the superposition of the segments'
submovements (``x(t) = x_0 + sum_k (x_k+1 - x_k) mj((t - t_k) / T_k)``), each lasting
``T_k = (1 + blend) (t_k+1 - t_k)``, clipped so that it ends by the next keyframe
marked ``stop``: there the motion does come to rest (start, end, and where a defect
makes the operator stop). With ``blend = 0`` the keyframes are reached exactly.

:class:`Timeline` also does the edits the defects need: cut a segment at an instant
(the operator stops there), shift the rest later (a pause), insert keyframes (going
back and redoing a phase).

Plan steps (1-based, the task file's ``plan``): 1 reach the can, 2 grasp it, 3 lift
it, 4 put it back down, 5 release it and retract the arm.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: Right-arm poses (rad): shoulder pitch, roll, yaw, elbow, wrist roll, pitch, yaw.
#: All lie well inside the URDF limits (``robots.py``); ``kinematics.py`` turns them
#: into hand positions for the rendered view.
REST = np.array([-0.05, -0.05, -0.30, 1.50, 0.00, -0.40, 0.10])
PRE_GRASP = np.array([-0.46, -0.21, -0.08, 0.70, 0.10, -0.55, 0.60])
GRASP = np.array([-0.69, -0.18, -0.01, 0.23, 0.15, -0.50, 0.90])
LIFT = np.array([-0.79, -0.22, -0.02, 0.53, 0.15, -0.55, 0.90])

#: The left arm's rest pose: the mirror image of ``REST`` (roll and yaw change sign).
LEFT_REST = REST * np.array([1.0, -1.0, -1.0, 1.0, -1.0, 1.0, -1.0])

PLAN = (
    "Reach the can with the right hand",
    "Grasp the can",
    "Lift the can",
    "Put the can back down",
    "Release it and retract the arm",
)

#: Nominal duration (s) of each segment of the pick and its relative spread; the
#: keyframe that *starts* a segment carries the segment's plan step.
_SEGMENTS: tuple[tuple[str, int, float, float], ...] = (
    # name, plan step, nominal seconds, relative spread
    ("idle_start", 1, 0.6, 0.30),
    ("reach", 1, 2.0, 0.20),
    ("approach", 1, 1.15, 0.20),
    ("settle", 2, 0.3, 0.30),
    ("close", 2, 0.65, 0.20),
    ("hold", 3, 0.35, 0.30),
    ("lift", 3, 1.65, 0.20),
    ("hold_up", 4, 0.65, 0.30),
    ("put_down", 4, 1.65, 0.20),
    ("settle_down", 5, 0.3, 0.30),
    ("open", 5, 0.55, 0.20),
    ("retract", 5, 1.0, 0.20),
    ("to_rest", 5, 1.7, 0.20),
    ("idle_end", 5, 0.5, 0.30),
)


def min_jerk(s: np.ndarray | float) -> np.ndarray:
    """Minimum-jerk blend ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass(frozen=True)
class Keyframe:
    """An intended state at ``t`` (a via point; reached at rest when ``stop``).

    ``subtask`` is the 1-based plan step of the segment that starts here; ``name``
    names that segment (``reach``, ``lift``, ...).
    """

    t: float
    arm: np.ndarray
    closure: float
    subtask: int
    name: str = ""
    stop: bool = False


@dataclass
class Timeline:
    """Keyframes in time order; the motion is the superposition of minimum-jerk
    submovements, one per segment (module docstring)."""

    keyframes: list[Keyframe]
    blend: float = 0.35

    @property
    def duration(self) -> float:
        """Time of the last keyframe (s)."""
        return self.keyframes[-1].t

    def _times(self) -> np.ndarray:
        return np.array([k.t for k in self.keyframes])

    def segment_index(self, t: float) -> int:
        """Index k of the segment ``[t_k, t_k+1)`` holding ``t`` (clamped to the ends)."""
        k = int(np.searchsorted(self._times(), t, side="right")) - 1
        return min(max(k, 0), len(self.keyframes) - 2)

    def submovement_durations(self) -> np.ndarray:
        """``T_k = min((1 + blend)(t_k+1 - t_k), t_stop - t_k)``, ``t_stop`` the next stop."""
        times = self._times()
        stops = np.array([k.stop for k in self.keyframes])
        stops[-1] = True
        out = np.empty(len(times) - 1)
        for k in range(len(times) - 1):
            nxt = k + 1 + int(np.argmax(stops[k + 1:]))
            span = (1.0 + self.blend) * (times[k + 1] - times[k])
            out[k] = max(min(span, times[nxt] - times[k]), 1e-9)
        return out

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arm targets (N, 7), closure (N,) and plan step (N,) at the times ``t``.

        The superposition of the segments' minimum-jerk submovements (module docstring);
        before the first keyframe the first state holds, after the last the last.
        """
        t = np.asarray(t, dtype=np.float64)
        times = self._times()
        arms = np.stack([k.arm for k in self.keyframes])
        closures = np.array([k.closure for k in self.keyframes])
        steps = np.array([k.subtask for k in self.keyframes])
        w = min_jerk((t[:, None] - times[None, :-1]) / self.submovement_durations()[None, :])
        arm = arms[0] + w @ np.diff(arms, axis=0)
        closure = closures[0] + w @ np.diff(closures)
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        step = np.where(t >= times[-1], steps[-1], steps[k])
        return arm, closure, step

    def at(self, t: float) -> Keyframe:
        """The interpolated state at ``t`` as a keyframe of the segment holding it."""
        arm, closure, _ = self.sample(np.array([t]))
        seg = self.keyframes[self.segment_index(t)]
        return Keyframe(t, arm[0], float(closure[0]), seg.subtask, seg.name)

    def split(self, t: float) -> int:
        """Make ``t`` a stop keyframe (the motion comes to rest there); return its index.

        It holds the state the motion had reached at ``t``; the submovements under way
        are shortened to end there: the operator stops on the way.
        """
        for i, k in enumerate(self.keyframes):
            if abs(k.t - t) < 1e-9:
                self.keyframes[i] = replace(k, stop=True)
                return i
        i = self.segment_index(t) + 1
        self.keyframes.insert(i, replace(self.at(t), stop=True))
        return i

    def shift_after(self, index: int, dt: float) -> None:
        """Delay every keyframe after ``index`` by ``dt`` seconds."""
        for i in range(index + 1, len(self.keyframes)):
            self.keyframes[i] = replace(self.keyframes[i], t=self.keyframes[i].t + dt)

    def insert_after(self, index: int, keyframes: list[Keyframe]) -> None:
        """Insert keyframes (already timed, in order) right after ``index``."""
        self.keyframes[index + 1:index + 1] = keyframes

    def truncate(self, t: float) -> None:
        """End the motion at ``t``: the state reached there holds afterwards."""
        i = self.split(t)
        del self.keyframes[i + 1:]

    def hold_until(self, t_end: float) -> None:
        """Append a keyframe repeating the last state at ``t_end`` (a final hold)."""
        last = self.keyframes[-1]
        if t_end > last.t + 1e-9:
            self.keyframes.append(replace(last, t=t_end, stop=True))

    def step_starts(self) -> dict[int, float]:
        """Time at which each plan step is first worked on."""
        out: dict[int, float] = {}
        for k in self.keyframes[:-1]:
            out.setdefault(k.subtask, k.t)
        return out

    def first_keyframe_of(self, subtask: int) -> int:
        """Index of the first keyframe starting a segment of plan step ``subtask``."""
        for i, k in enumerate(self.keyframes):
            if k.subtask == subtask:
                return i
        return 0

    def named(self, name: str) -> Keyframe:
        """The first keyframe starting the segment called ``name``."""
        for k in self.keyframes:
            if k.name == name:
                return k
        raise KeyError(name)


@dataclass(frozen=True)
class MotionStyle:
    """How an operator moves: pace, variability of timing and of the poses."""

    pace: float = 1.0          # multiplies every segment duration
    timing_spread: float = 1.0  # multiplies the relative spread of durations
    pose_jitter: float = 0.03  # rad, std of the per-episode pose offsets
    open_closure: tuple[float, float] = (0.10, 0.15)
    grasp_closure: tuple[float, float] = (0.50, 0.60)
    blend: float = 0.35        # overlap of successive submovements (see Timeline)


EXPERT = MotionStyle(pace=0.85, timing_spread=0.5, pose_jitter=0.02, blend=0.45)
OPERATOR = MotionStyle(pace=1.0, timing_spread=1.0, pose_jitter=0.035, blend=0.4)


def pick_timeline(rng: np.random.Generator, style: MotionStyle = OPERATOR,
                  duration: float | None = None) -> Timeline:
    """The keyframes of one clean pick, with human-like variation drawn from ``rng``.

    Each segment lasts ``pace * nominal * (1 + spread * N(0, 1) / 2)`` seconds (at least
    a third of nominal); with ``duration`` all are scaled to sum to it. The can's
    place varies per episode: the grasp pose gets an offset of ``pose_jitter`` rad per
    shoulder/elbow joint, shared by the lift pose (the lift is a move up from there).
    """
    jit = np.zeros(7)
    jit[:4] = rng.normal(0.0, style.pose_jitter, 4)
    jit[4:] = rng.normal(0.0, style.pose_jitter * 0.5, 3)
    rest = REST + rng.normal(0.0, 0.01, 7)
    pre = PRE_GRASP + 0.6 * jit + rng.normal(0.0, style.pose_jitter * 0.4, 7)
    grasp = GRASP + jit
    lift = LIFT + jit + rng.normal(0.0, style.pose_jitter * 0.4, 7)
    c_open = float(rng.uniform(*style.open_closure))
    c_grasp = float(rng.uniform(*style.grasp_closure))
    secs = []
    for _, _, nominal, spread in _SEGMENTS:
        f = 1.0 + spread * style.timing_spread * float(rng.normal()) / 2.0
        secs.append(style.pace * nominal * max(f, 1.0 / 3.0))
    if duration is not None:
        secs = [s * duration / sum(secs) for s in secs]
    # (arm, closure) reached at the end of each segment, in _SEGMENTS order.
    ends = [(rest, c_open), (pre, c_open), (grasp, c_open), (grasp, c_open),
            (grasp, c_grasp), (grasp, c_grasp), (lift, c_grasp), (lift, c_grasp),
            (grasp, c_grasp), (grasp, c_grasp), (grasp, c_open), (pre, c_open),
            (rest, c_open), (rest, c_open)]
    kfs: list[Keyframe] = []
    t, arm, closure = 0.0, rest, c_open
    for (name, step, _, _), dt, (arm_end, c_end) in zip(_SEGMENTS, secs, ends, strict=True):
        kfs.append(Keyframe(t, arm, closure, step, name, stop=not kfs))
        t, arm, closure = t + dt, arm_end, c_end
    kfs.append(Keyframe(t, arm, closure, _SEGMENTS[-1][1], "end", stop=True))
    return Timeline(kfs, blend=style.blend)
