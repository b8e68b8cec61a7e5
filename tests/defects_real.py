"""Defects injected into copies of real G1 episodes, for the engine's acceptance tests.

Each injector takes an :class:`Episode` (left untouched) and returns an
:class:`Injected`: a modified copy, the metric that must flag it and the time window
``[t_start, t_end)`` (seconds from the first frame) the defect occupies. The measured
state follows the modified command (the robot tracks it), so state and command stay
consistent. The defects are those of ``peers.md`` ("How they do on real G1 data"):

- :func:`tremor`: 5-7 Hz, ~0.05 rad oscillation on three right-arm joints for 3-4 s
  (raised-cosine onset and decay of 0.2 s) -> ``ldlj``;
- :func:`chatter`: the right hand toggles fully open / fully closed 3-4 times a second
  for 3 s (each toggle takes 2 frames) -> ``gripper_chatter``;
- :func:`stall`: the arms and hands hold their pose for 6 s inserted in the middle
  (the episode grows by 6 s), the arm command wandering as a random walk whose steps
  have a norm of ~0.003 rad over the arm joints, tied back to the held pose at the end
  (tracking drift; the real G1 idle command steps by 0.001 rad per joint, 0.004-0.006
  rad in norm) -> ``static_fraction``;
- :func:`pin_to_limit`: a right-arm joint's command moves to its nearest URDF limit
  (0.4 s minimum-jerk ramp), stays pinned for 3 s, then returns -> ``action_saturation``;
- :func:`retrace`: at time ``at`` the arms go back along their last ``back_s`` (2.25) s
  in reverse order (played at 0.7-1.3x, with a 1-2 Hz wobble of ~0.015 rad per joint),
  then do that motion forward again, and the original continues (the episode grows)
  -> ``backtracking`` (``TIMING_INJECTORS``);
- :func:`cut`: the recording stops at a fraction of its duration -> ``incomplete``
  (``TIMING_INJECTORS``).

Real episodes carry camera references; a defect that changes the timeline drops them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from dqaf_tui.episode import Episode
from dqaf_tui.robots import ARMS, BodyPart

TREMOR_JOINTS = ("kRightShoulderPitch", "kRightElbow", "kRightWristPitch")


@dataclass(frozen=True)
class Injected:
    """A damaged copy of an episode and where its defect lies."""

    episode: Episode
    metric: str
    t_start: float
    t_end: float
    detail: str


def _copy(ep: Episode, state: np.ndarray, command: np.ndarray, t: np.ndarray | None = None,
          suffix: str = "") -> Episode:
    if t is None:
        return replace(ep, id=ep.id + suffix, state=state, command=command,
                       warnings=list(ep.warnings), meta=dict(ep.meta))
    return replace(ep, id=ep.id + suffix, t=t, state=state, command=command, frames={},
                   warnings=list(ep.warnings), meta=dict(ep.meta))


def _col(ep: Episode, name: str) -> int:
    return ep.robot.joint_names.index(name)


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def _taper(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    up = np.clip((t - start) / ramp, 0.0, 1.0)
    down = np.clip((end - t) / ramp, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down))


def tremor(ep: Episode, start: float, seconds: float = 3.5, freq: float = 6.0,
           amplitude: float = 0.05, seed: int = 0) -> Injected:
    """Add a tremor of ``freq`` Hz and ``amplitude`` rad to ``TREMOR_JOINTS``."""
    if not (5.0 <= freq <= 7.0 and 3.0 <= seconds <= 4.0):
        raise ValueError("the tremor defect is 5-7 Hz for 3-4 s")
    rng = np.random.default_rng(seed)
    t = ep.t - ep.t[0]
    end = start + seconds
    env = _taper(t, start, end, 0.2)
    cmd, state = ep.command.copy(), ep.state.copy()
    for name in TREMOR_JOINTS:
        j = _col(ep, name)
        wave = amplitude * env * np.sin(2 * np.pi * freq * t + rng.uniform(0, 2 * np.pi))
        cmd[:, j] += wave
        state[:, j] += wave
    return Injected(_copy(ep, state, cmd, suffix="+tremor"), "ldlj", start, end,
                    f"{freq:g} Hz, {amplitude:g} rad on {', '.join(TREMOR_JOINTS)}")


def chatter(ep: Episode, start: float, seconds: float = 3.0, rate: float = 3.5
            ) -> Injected:
    """Toggle the right hand between its episode's open and closed poses, ``rate``
    toggles per second."""
    if not 3.0 <= rate <= 4.0:
        raise ValueError("the chatter defect toggles 3-4 times per second")
    sl = ep.robot.slices()[BodyPart.RIGHT_HAND]
    t = ep.t - ep.t[0]
    end = start + seconds
    cmd, state = ep.command.copy(), ep.state.copy()
    closure = ep.hand_closure(BodyPart.RIGHT_HAND)
    assert closure is not None
    q = ep.command[:, sl]
    open_pose, closed_pose = q[int(np.argmin(closure))], q[int(np.argmax(closure))]
    i0 = int(np.searchsorted(t, start))
    was_closed = closure[i0] > 0.5 * (closure.min() + closure.max())
    inside = (t >= start) & (t < end)
    k = np.floor((t[inside] - start) * rate).astype(int)      # toggles done so far
    frac = np.clip((t[inside] - start - k / rate) * ep.fps / 2.0, 0.0, 1.0)  # 2 frames
    closed_now = (k % 2 == 0) != was_closed                 # after toggle k
    closed_before = (k % 2 == 1) != was_closed
    target = np.where(closed_now[:, None], closed_pose, open_pose)
    before = np.where(closed_before[:, None], closed_pose, open_pose)
    before[k == 0] = q[inside][k == 0]
    cmd[inside, sl] = before + (target - before) * frac[:, None]
    after = (t >= end) & (t < end + 0.3)
    if after.any():
        w = _min_jerk((t[after] - end) / 0.3)[:, None]
        cmd[after, sl] = cmd[inside, sl][-1] + (q[after] - cmd[inside, sl][-1]) * w
    state[:, sl] = cmd[:, sl]
    return Injected(_copy(ep, state, cmd, suffix="+chatter"), "gripper_chatter", start, end,
                    f"right hand, {rate:g} toggles/s")


def stall(ep: Episode, at: float, seconds: float = 6.0, drift: float = 0.003,
          seed: int = 0) -> Injected:
    """Insert ``seconds`` of held pose at time ``at``; the arm command drifts by steps
    of norm ~``drift`` rad."""
    rng = np.random.default_rng(seed)
    t = ep.t - ep.t[0]
    i0 = min(int(np.searchsorted(t, at)), ep.n_frames - 2)
    k = round(seconds * ep.fps)
    arms = ep.robot.columns(ARMS)
    per_joint = drift / np.sqrt(arms.size)
    walk = np.cumsum(rng.normal(0.0, per_joint, (k, arms.size)), axis=0)
    walk -= np.linspace(0.0, 1.0, k)[:, None] * walk[-1]     # back to the held pose
    held_cmd = np.repeat(ep.command[i0:i0 + 1], k, axis=0)
    held_state = np.repeat(ep.state[i0:i0 + 1], k, axis=0)
    held_cmd[:, arms] += walk
    held_state[:, arms] += walk
    cmd = np.concatenate([ep.command[:i0 + 1], held_cmd, ep.command[i0 + 1:]])
    state = np.concatenate([ep.state[:i0 + 1], held_state, ep.state[i0 + 1:]])
    t_new = np.arange(len(cmd), dtype=np.float64) / ep.fps
    t0 = float(t_new[i0 + 1])
    return Injected(_copy(ep, state, cmd, t_new, suffix="+stall"), "static_fraction",
                    t0, t0 + seconds, f"{seconds:g} s hold, {drift:g} rad drift steps")


def pin_to_limit(ep: Episode, start: float, seconds: float = 3.0,
                 joint: str = "kRightElbow", ramp: float = 0.4) -> Injected:
    """Drive ``joint``'s command to its nearest URDF limit and hold it there."""
    j = _col(ep, joint)
    lower, upper = ep.robot.limits()
    t = ep.t - ep.t[0]
    end = start + seconds
    i0 = min(int(np.searchsorted(t, start)), ep.n_frames - 1)
    v = float(ep.command[i0, j])
    limit = upper[j] if upper[j] - v < v - lower[j] else lower[j]
    w_up = _min_jerk((t - (start - ramp)) / ramp)
    w_down = 1.0 - _min_jerk((t - end) / ramp)
    w = np.where(t < start, w_up, np.where(t < end, 1.0, w_down))
    cmd, state = ep.command.copy(), ep.state.copy()
    cmd[:, j] += w * (limit - cmd[:, j])
    state[:, j] = cmd[:, j]
    return Injected(_copy(ep, state, cmd, suffix="+saturation"), "action_saturation",
                    start, end, f"{joint} pinned at {limit:+.4f} rad")


INJECTORS = {"jerk": tremor, "chatter": chatter, "stall": stall, "saturation": pin_to_limit}


def _wobble(n: int, dims: int, fps: float, amplitude: float,
            rng: np.random.Generator) -> np.ndarray:
    """(n, dims) smooth wobble: per column the mean of two sines of random frequency in
    1-2 Hz and random phase, times ``amplitude``, raised-cosine tapered over 0.3 s at
    both ends (zero at the first and last sample)."""
    t = np.arange(n) / fps
    f = rng.uniform(1.0, 2.0, (2, dims))
    phase = rng.uniform(0.0, 2 * np.pi, (2, dims))
    wave = np.sin(2 * np.pi * f[None] * t[:, None, None] + phase[None]).mean(axis=1)
    return amplitude * _taper(t, 0.0, float(t[-1]), min(0.3, 0.5 * float(t[-1])))[:, None] \
        * wave


def retrace(ep: Episode, at: float, back_s: float = 2.25, speed_back: float = 0.8,
            speed_forward: float = 1.2, wobble: float = 0.015, seed: int = 0) -> Injected:
    """At the sample nearest after ``at``, insert the arms' way back along their last
    ``back_s`` seconds (the reversed copy, played at ``speed_back``), then the same motion
    forward again (at ``speed_forward``); the original then continues from ``at``.

    The inserted arm command (and state, which follows its own past the same way) is
    the original's linear interpolation at the mapped source times plus a wobble
    (``_wobble``) of ``wobble`` rad per joint over the whole insertion; the hands hold
    their value at ``at``. The episode grows by ``back_s / speed_back + back_s /
    speed_forward`` seconds; the window runs from ``at`` to the end of the redo.
    """
    if not (0.5 <= speed_back <= 2.0 and 0.5 <= speed_forward <= 2.0):
        raise ValueError("speeds are ratios near 1 (the retrace defect is 0.7-1.3x)")
    rng = np.random.default_rng(seed)
    t = ep.t - ep.t[0]
    i0 = min(int(np.searchsorted(t, at)), ep.n_frames - 2)
    t_at = float(t[i0])
    if t_at - back_s < 0.0:
        raise ValueError(f"cannot go back {back_s:g} s from {t_at:.2f} s")
    n_back = round(back_s / speed_back * ep.fps)
    n_fwd = round(back_s / speed_forward * ep.fps)
    src = np.concatenate([t_at - back_s * np.arange(1, n_back + 1) / n_back,
                          t_at - back_s + back_s * np.arange(1, n_fwd + 1) / n_fwd])
    arms = ep.robot.columns(ARMS)
    wave = _wobble(len(src), arms.size, ep.fps, wobble, rng)
    parts = []
    for arr in (ep.command, ep.state):
        ins = np.repeat(arr[i0:i0 + 1], len(src), axis=0)
        for c, j in enumerate(arms):
            ins[:, j] = np.interp(src, t, arr[:, j]) + wave[:, c]
        parts.append(np.concatenate([arr[:i0 + 1], ins, arr[i0 + 1:]]))
    cmd, state = parts
    t_new = np.arange(len(cmd), dtype=np.float64) / ep.fps
    t_end = float(t_new[i0 + len(src)])
    return Injected(_copy(ep, state, cmd, t_new, suffix="+retrace"), "backtracking",
                    t_at, t_end,
                    f"back {back_s:g} s at {speed_back:g}x, forward again at "
                    f"{speed_forward:g}x, wobble {wobble:g} rad")


def cut(ep: Episode, fraction: float = 0.5) -> Injected:
    """The recording stopped at ``fraction`` of its duration (camera frames dropped)."""
    if not 0.0 < fraction < 1.0:
        raise ValueError("the cut lies inside the recording")
    t = ep.t - ep.t[0]
    at = fraction * ep.duration
    keep = t < at
    t_new = t[keep].copy()
    return Injected(_copy(ep, ep.state[keep].copy(), ep.command[keep].copy(), t_new,
                          suffix="+cut"), "incomplete", max(0.0, at - 2.5), at,
                    f"recording cut at {at:.2f} s of {ep.duration:.2f} s")


TIMING_INJECTORS = {"retrace": retrace, "cut": cut}
