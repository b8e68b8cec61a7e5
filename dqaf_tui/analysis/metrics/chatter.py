"""Gripper chatter: open/close transitions of the hand commands per second.

Per hand ``h`` with command closure ``c_t`` (0 open .. 1 closed, the robot profile's
hand model; multi-joint hands use the mean normalized closure) and closure range
``[lo, hi]`` (``MetricConfig.hand_range[h]`` when calibrated, else the observed P1 and
P99 of ``c`` over the episode, robust to a few spikes)::

    b_t = 1            if c_t > lo + close (hi - lo)       (close = 0.6)
    b_t = 0            if c_t < lo + open  (hi - lo)       (open  = 0.4)
    b_t = b_{t-1}      otherwise (hysteresis; before the first decision: that decision)
    rho(window) = (1 / T) sum_h sum_{t in window} |b_t - b_{t-1}|

with ``T = t[stop-1] - t[start] + dt`` the window's duration in seconds. A transition
belongs to the window holding its second sample, so consecutive windows share out
the episode's transitions exactly. The bands are relative to the hand's range: a
large object grasped at 45 % closure still counts as a grasp, and noise around one
level never crosses both bands. A hand whose range is below ``chatter_min_range``
(it never moved) has no transitions.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from dqaf_tui.analysis.metrics.inputs import MetricInput, MetricTexts, StepEvidence


def hysteresis(c: np.ndarray, close_above: float, open_below: float) -> np.ndarray:
    """Binary state (N,) int8 of ``c``: 1 above ``close_above``, 0 below ``open_below``,
    else the previous state; the start takes the first decided state (all 0 if none)."""
    n = c.size
    decided = np.full(n, -1, dtype=np.int8)
    decided[c > close_above] = 1
    decided[c < open_below] = 0
    idx = np.where(decided >= 0, np.arange(n), -1)
    np.maximum.accumulate(idx, out=idx)
    first = np.flatnonzero(decided >= 0)
    if first.size == 0:
        return np.zeros(n, dtype=np.int8)
    idx[idx < 0] = first[0]
    return decided[idx]


class Chatter:
    """Gripper chatter, transitions per second summed over hands (module docstring).

    Defaults (uncalibrated): episode 0.5/s, segment 1.2/s. A pick-and-place closes and
    opens each hand once or twice: 2-4 transitions in 10-20 s is 0.1-0.4/s; a quick
    re-grasp puts 2 transitions (0.8/s) in a 2.5 s segment, 3 or more (1.2/s) in one
    segment is toggling, and the default spread (half the threshold) makes 5 or more
    a major error. Threshold floors: episode 0.5/s (one transition per 2 s is never
    chatter), segment 0.8/s (a grasp and a release, or a quick re-grasp, in one 2.5 s
    segment is normal handling: only a third transition exceeds); spread floor 0.4/s
    (one transition per 2.5 s segment). Smooth experts that grasp once in a segment
    give a segment P95 of 0.4/s, which would make a quick re-grasp a violation.

    Evidence: ``transitions`` (N,) transitions at each step, all hands; ``state_<hand>``
    (N,) int8 binary state per hand; scalars ``<hand>_lo`` and ``<hand>_hi`` (range).
    """

    name = "gripper_chatter"
    unit = "transitions/s"
    default_threshold = MappingProxyType({"episode": 0.5, "segment": 1.2})
    threshold_floor = MappingProxyType({"episode": 0.5, "segment": 0.8})
    spread_floor = MappingProxyType({"episode": 0.4, "segment": 0.4})
    median_margin = 0.0
    texts = MetricTexts.of("chatter", "the hand is opening and closing repeatedly",
                           "grip, grasp, close, closed, open, hand, fingers, squeeze, once, pulse")
    weight = 1.0

    def steps(self, inp: MetricInput) -> StepEvidence:
        n, cfg = inp.n, inp.config
        total = np.zeros(n, dtype=np.int64)
        ev = StepEvidence(self.name, {"transitions": total})
        if not inp.hands:
            ev.notes.append("no hand: gripper chatter undefined")
            return ev
        if n < 2:
            ev.notes.append(f"{n} sample(s): gripper chatter undefined")
            return ev
        ranges = cfg.hand_range or {}
        for hand, c in inp.hands.items():
            if hand in ranges:
                lo, hi = (float(v) for v in ranges[hand])
            else:
                lo, hi = inp.closure_ranges()[hand]
            ev.scalars[f"{hand}_lo"], ev.scalars[f"{hand}_hi"] = lo, hi
            if not hi - lo >= cfg.chatter_min_range:
                state = np.zeros(n, dtype=np.int8)
                ev.notes.append(f"{hand}: closure range {hi - lo:.3f} below "
                                f"{cfg.chatter_min_range}: the hand never toggles")
            else:
                span = hi - lo
                state = hysteresis(c, lo + cfg.chatter_close * span,
                                   lo + cfg.chatter_open * span)
                total[1:] += np.abs(np.diff(state))
            ev.arrays[f"state_{hand}"] = state
        ev.scalars["defined"] = 1.0
        return ev

    def window(self, inp: MetricInput, ev: StepEvidence, start: int, stop: int
               ) -> float | None:
        duration = inp.duration(start, stop)
        if not ev.scalars.get("defined") or duration <= 0:
            return None
        return float(ev.arrays["transitions"][start:stop].sum()) / duration
