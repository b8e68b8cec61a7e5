"""Injectable teleoperation defects, each at a chosen window (seconds of the episode).

Windows are given in the time of the finished episode. Kinds that change the timing
(``stall``, ``backtrack``) make the episode longer by the window's length; ``incomplete``
ends it. The others alter the command signals inside the window:

- ``jerk``: tremor, ``A u_j sin(2 pi f t + phi_j)`` on the right-arm IK target with
  ``f`` in 4-8 Hz, ``A`` in 0.03-0.08 rad (amplitude as recorded: it is divided by the
  recorder filter's gain at ``f``), ``u_j`` in [0.4, 1] per joint, tapered ends.
- ``chatter``: the right hand toggles between open and closed, ``f`` = 2-3.5 open/close
  cycles per second (twice as many transitions), each toggle a 0.06 s ramp.
- ``stall``: from ``start`` the command holds still (only the operator's drift moves
  it) until ``end``; the rest of the motion follows, shifted by ``end - start``.
- ``saturation``: arm joint(s) (default wrist pitch and yaw) are driven 0.15 rad past
  their nearest URDF limit, so the IK clamp pins them there over the whole window
  (they get there, and come back, at up to 2.5 rad/s, just outside the window).
- ``backtrack``: at ``start`` the operator goes back to the state that began the
  previous plan step (in 40 % of the window), then redoes the motion from there,
  reaching the ``start`` state again at ``end``.
- ``incomplete``: the operator stops at ``start`` and the recording ends at ``end``
  (``end >= start``): the remaining plan steps are never done.

A defect without a window gets one in the phase where it typically happens
(:func:`auto_window`), drawn from the episode's random generator.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from dqaf_tui.simulate.motion import Keyframe, Timeline, min_jerk
from dqaf_tui.simulate.pipeline import filter_gain


class DefectKind(StrEnum):
    JERK = "jerk"
    CHATTER = "chatter"
    STALL = "stall"
    SATURATION = "saturation"
    BACKTRACK = "backtrack"
    INCOMPLETE = "incomplete"


TIMING_KINDS = (DefectKind.STALL, DefectKind.BACKTRACK)
SIGNAL_KINDS = (DefectKind.JERK, DefectKind.CHATTER, DefectKind.SATURATION)
#: Right-arm joints pinned by default by ``saturation`` (wrist pitch, wrist yaw).
SATURATED_JOINTS = (5, 6)
SATURATION_OVERSHOOT = 0.15
SATURATION_PEAK_SPEED = 2.5
CHATTER_RAMP = 0.06


@dataclass(frozen=True)
class Defect:
    """One defect; ``start``/``end`` None means "choose a typical window"."""

    kind: DefectKind
    start: float | None = None
    end: float | None = None
    amplitude: float | None = None   # jerk: rad, as recorded
    frequency: float | None = None   # jerk: Hz; chatter: open/close cycles per second
    joints: tuple[int, ...] | None = None  # saturation: right-arm joint indices 0..6

    @property
    def has_window(self) -> bool:
        return self.start is not None and self.end is not None

    def __str__(self) -> str:
        if not self.has_window:
            return self.kind.value
        return f"{self.kind.value}:{self.start:g}-{self.end:g}"


def parse_defect(text: str) -> Defect:
    """``KIND``, ``KIND:START-END`` or ``incomplete:START`` (seconds) -> Defect.

    Raises ValueError with a message naming what is wrong.
    """
    kind_s, _, window = text.strip().partition(":")
    try:
        kind = DefectKind(kind_s.strip().lower())
    except ValueError:
        known = ", ".join(k.value for k in DefectKind)
        raise ValueError(f"unknown defect kind {kind_s!r} (known: {known})") from None
    if not window:
        return Defect(kind)
    start_s, dash, end_s = window.partition("-")
    try:
        start = float(start_s)
        end = float(end_s) if dash else start
    except ValueError:
        raise ValueError(f"defect {text!r}: window must be START-END in seconds, "
                         "e.g. chatter:4-6.5") from None
    if not (np.isfinite(start) and np.isfinite(end)) or start < 0:
        raise ValueError(f"defect {text!r}: times must be finite and >= 0")
    if not dash and kind is not DefectKind.INCOMPLETE:
        raise ValueError(f"defect {text!r}: give a window START-END (only incomplete "
                         "accepts a single time)")
    if end < start or (end == start and kind is not DefectKind.INCOMPLETE):
        raise ValueError(f"defect {text!r}: the window must end after it starts")
    return Defect(kind, start, end)


@dataclass(frozen=True)
class Cause:
    """Ground truth of one defect in the written episode."""

    kind: DefectKind
    t_start: float
    t_end: float


def auto_window(kind: DefectKind, tl: Timeline, rng: np.random.Generator,
                ) -> tuple[float, float]:
    """A typical window for ``kind`` in this timeline (see the module docstring)."""
    t = {k.name: k.t for k in reversed(tl.keyframes)}  # first keyframe of each name

    def within(a: str, b: str, lo: float, hi: float) -> float:
        return t[a] + rng.uniform(lo, hi) * (t[b] - t[a])

    if kind is DefectKind.JERK:
        s = within("lift", "hold_up", 0.5, 0.8)
        return s, s + rng.uniform(1.5, 2.5)
    if kind is DefectKind.CHATTER:
        s = t["settle"] + rng.uniform(0.0, 0.2)
        return s, s + rng.uniform(1.2, 2.0)
    if kind is DefectKind.STALL:
        s = within("reach", "approach", 0.4, 0.7)
        return s, s + rng.uniform(3.5, 5.5)
    if kind is DefectKind.SATURATION:
        s = within("lift", "hold_up", 0.5, 0.7)
        return s, s + rng.uniform(1.5, 2.5)
    if kind is DefectKind.BACKTRACK:
        s = within("lift", "hold_up", 0.6, 0.8)
        return s, s + rng.uniform(3.5, 4.5)
    s = within("put_down", "settle_down", 0.3, 0.7)
    return s, s + rng.uniform(0.3, 0.8)


def stall(tl: Timeline, start: float, end: float) -> None:
    """Hold the state of ``start`` until ``end``; delay the rest by ``end - start``."""
    i = tl.split(start)
    here = tl.keyframes[i]
    tl.keyframes[i] = replace(here, name="stall")
    tl.shift_after(i, end - start)
    tl.insert_after(i, [replace(here, t=end)])


def backtrack(tl: Timeline, start: float, end: float, return_share: float = 0.4) -> None:
    """Go back to the keyframe that began the previous plan step, then redo up to
    ``start``'s state, reached again at ``end``; delay the rest by ``end - start``.

    The redo keeps the original relative timing, scaled by
    ``(1 - return_share) (end - start) / (start - t_back)``.
    """
    i = tl.split(start)
    here = tl.keyframes[i]
    b = min(tl.first_keyframe_of(max(1, here.subtask - 1)), i)
    if b >= i:
        raise ValueError("a backtrack needs some motion before its start")
    d = end - start
    d_ret = return_share * d
    t_back = tl.keyframes[b].t
    scale = (d - d_ret) / max(start - t_back, 1e-6)
    redo: list[Keyframe] = [replace(tl.keyframes[j], t=start + d_ret + (tl.keyframes[j].t
                                                                         - t_back) * scale)
                            for j in range(b, i)]
    redo[0] = replace(redo[0], stop=True)  # the turning point
    redo.append(replace(here, t=end))
    tl.keyframes[i] = replace(here, name="backtrack")
    tl.shift_after(i, d)
    tl.insert_after(i, redo)


def incomplete(tl: Timeline, start: float, end: float) -> None:
    """Stop the motion at ``start``; the recording ends at ``end``."""
    tl.truncate(start)
    tl.hold_until(end)


def _taper(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """1 inside ``[start + ramp, end - ramp]``, raised-cosine ramps, 0 outside."""
    r = max(min(ramp, (end - start) / 4.0), 1e-6)
    up = np.clip((t - start) / r, 0.0, 1.0)
    down = np.clip((end - t) / r, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down))


def jerk(arm: np.ndarray, t: np.ndarray, d: Defect, fps: float,
         rng: np.random.Generator) -> None:
    """Add the tremor of ``d`` to the right-arm IK targets ``arm`` (N, 7) in place."""
    assert d.start is not None and d.end is not None
    f = d.frequency if d.frequency is not None else rng.uniform(4.0, 8.0)
    f = min(f, 0.4 * fps)  # stay clear of the Nyquist rate
    amp = d.amplitude if d.amplitude is not None else rng.uniform(0.03, 0.08)
    u = rng.uniform(0.4, 1.0, arm.shape[1])
    phase = rng.uniform(0.0, 2.0 * np.pi, arm.shape[1])
    env = _taper(t, d.start, d.end, 0.15)
    wave = np.sin(2.0 * np.pi * f * t[:, None] + phase) * u
    arm += (amp / filter_gain(f, fps)) * env[:, None] * wave


def chatter(closure: np.ndarray, t: np.ndarray, d: Defect, low: float, high: float,
            rng: np.random.Generator) -> None:
    """Toggle the hand closure ``closure`` (N,) between ``low`` and ``high`` in place.

    The first toggle goes to the level opposite to the hand's state at ``start``; after
    ``end`` the closure ramps back to its planned value.
    """
    assert d.start is not None and d.end is not None
    f = d.frequency if d.frequency is not None else rng.uniform(2.0, 3.5)
    half = 1.0 / (2.0 * f)
    nominal = closure.copy()
    i0 = int(np.searchsorted(t, d.start))
    start_closed = nominal[min(i0, len(t) - 1)] > 0.5 * (low + high)
    levels = np.array([low, high])

    def level(k: np.ndarray) -> np.ndarray:
        # toggle k (0-based) goes to the opposite of the start state when k is even
        return levels[((k + (0 if start_closed else 1)) % 2).astype(int)]

    inside = (t >= d.start) & (t < d.end)
    k = np.floor((t[inside] - d.start) / half)
    tau = t[inside] - (d.start + k * half)
    prev = np.where(k == 0, nominal[inside], level(k - 1))
    closure[inside] = prev + (level(k) - prev) * min_jerk(tau / CHATTER_RAMP)
    after = (t >= d.end) & (t < d.end + CHATTER_RAMP * 2)
    if after.any() and inside.any():
        last = closure[inside][-1]
        w = min_jerk((t[after] - d.end) / (CHATTER_RAMP * 2))
        closure[after] = last + (nominal[after] - last) * w


def saturation(arm: np.ndarray, t: np.ndarray, d: Defect, lower: np.ndarray,
               upper: np.ndarray, fps: float) -> tuple[int, ...]:
    """Drive joints of ``arm`` (N, 7) past their nearest limit in place; returns them.

    The target moves (minimum jerk) to ``limit +- 0.15`` so that it is past the limit
    from 4 frames before ``start`` (the recorder filter's length) until ``end``, then
    returns to the plan. Each move lasts ``max(0.4, 1.875 D / 2.5)`` s for the largest
    distance ``D`` to travel: at most 2.5 rad/s at its peak.
    """
    assert d.start is not None and d.end is not None
    joints = d.joints if d.joints is not None else SATURATED_JOINTS
    i0 = min(int(np.searchsorted(t, d.start)), len(t) - 1)
    targets = {}
    for j in joints:
        v = arm[i0, j]
        to_upper = upper[j] - v < v - lower[j]
        targets[j] = upper[j] + SATURATION_OVERSHOOT if to_upper else \
            lower[j] - SATURATION_OVERSHOOT
    dist = max(abs(targets[j] - arm[i0, j]) for j in joints)
    ramp = max(0.4, 1.875 * dist / SATURATION_PEAK_SPEED)
    full = d.start - 4.0 / fps
    w_up = min_jerk((t - (full - ramp)) / ramp)
    w_down = 1.0 - min_jerk((t - d.end) / ramp)
    w = np.where(t < full, w_up, np.where(t <= d.end, 1.0, w_down))
    for j in joints:
        arm[:, j] += w * (targets[j] - arm[:, j])
    return tuple(joints)
