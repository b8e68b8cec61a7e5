"""The active part of an episode: from the first to the last deliberate motion.

Real operators stand still before they start and after they finish (0.5-4 s on real
G1 takes). That stillness is not hesitation: it is reported on its own (lead-in,
lead-out, a trim suggestion) and the static fraction is judged inside the active part
only (``method.md``, "Idle ends are not hesitation").

With ``x_t`` the arm command (N, A) in rad, ``c_t^h`` the closure of hand ``h`` and
``still_t`` the per-step stillness of the static fraction (``static.py``)::

    D         = max_t max(||x_t - x_0||, ||x_t - x_{N-1}||)       (the episode's reach)
    delta     = max(min_displacement, displacement_fraction * D)
    first     = first t with ||x_t - x_0|| > delta  or  |c_t^h - c_0^h| > hand_fraction R_h
    last      = last  t with ||x_t - x_{N-1}|| > delta or |c_t^h - c_{N-1}^h| > hand_fraction R_h
    start     = 1 + the last still step before ``first``   (0 if none)
    stop      = the first still step after ``last``       (N if none)

``R_h`` is the hand's closure range (P99 - P1; a hand whose range is below
``min_hand_range`` never counts). So the active part begins where the motion that
first takes the arm (or a hand) clearly away from its starting pose begins, and ends
where the motion that last brings it to its final pose ends; a twitch that leaves the
arm within ``delta`` of its rest pose belongs to the idle end. On the 12 real G1 pick
episodes the arm is within 0.013-0.045 rad of its first pose when the first still run
ends and moves 0.5-1.5 rad in all, hence ``delta = max(0.1 rad, 0.1 D)``.

An episode without any deliberate motion (``first`` not found) is active throughout:
a take that never moves is a stall, not an idle end.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

#: Displacement from the rest pose that is deliberate motion: at least this (rad) ...
MIN_DISPLACEMENT = 0.1
#: ... and at least this fraction of the episode's reach ``D``.
DISPLACEMENT_FRACTION = 0.1
#: A hand whose closure changes by this fraction of its range moved deliberately.
HAND_FRACTION = 0.25
#: Closure range below which a hand is taken not to have moved at all.
MIN_HAND_RANGE = 0.05


@dataclass(frozen=True)
class ActivePart:
    """Samples ``[start, stop)`` hold the deliberate motion; ``moved`` is False when
    the episode has none (then ``start = 0`` and ``stop = N``)."""

    start: int
    stop: int
    moved: bool

    def mask(self, n: int) -> np.ndarray:
        m = np.zeros(n, dtype=bool)
        m[self.start:self.stop] = True
        return m


def closure_ranges(hands: Mapping[str, np.ndarray]) -> dict[str, tuple[float, float]]:
    """``(P1, P99)`` of each hand's closure: the range ``R_h = P99 - P1``."""
    out: dict[str, tuple[float, float]] = {}
    for name, c in hands.items():
        lo, hi = np.percentile(c, [1.0, 99.0])
        out[name] = (float(lo), float(hi))
    return out


def _first_exceeding(dist: np.ndarray, hands: Mapping[str, np.ndarray],
                     ranges: Mapping[str, tuple[float, float]], delta: float, ref: int
                     ) -> int | None:
    """First step (counted from the ``ref`` end: 0 = first, -1 = last) whose arm pose
    lies more than ``delta`` from the pose at ``ref`` (``dist``: the distance of every
    step's pose from it), or whose hand closure has moved more than ``HAND_FRACTION``
    of its range from it; None if no step does."""
    order = slice(None) if ref == 0 else slice(None, None, -1)
    away = dist[order] > delta
    for name, c in hands.items():
        lo, hi = ranges[name]
        if hi - lo >= MIN_HAND_RANGE:
            away |= np.abs(c[order] - c[ref]) > HAND_FRACTION * (hi - lo)
    hits = np.flatnonzero(away)
    if not hits.size:
        return None
    return int(hits[0]) if ref == 0 else len(dist) - 1 - int(hits[0])


def active_part(arm: np.ndarray, hands: Mapping[str, np.ndarray], still: np.ndarray,
                ranges: Mapping[str, tuple[float, float]] | None = None) -> ActivePart:
    """The active part of an episode (module docstring). ``arm`` (N, A) arm command,
    ``hands`` name -> (N,) closure, ``still`` (N,) bool per-step stillness; ``ranges``
    the hands' :func:`closure_ranges` when the caller has them already."""
    n = len(still)
    if n == 0 or arm.shape[1] == 0:
        return ActivePart(0, n, False)
    from_first = np.linalg.norm(arm - arm[0], axis=1)
    from_last = np.linalg.norm(arm - arm[-1], axis=1)
    reach = max(float(from_first.max()), float(from_last.max()))
    delta = max(MIN_DISPLACEMENT, DISPLACEMENT_FRACTION * reach)
    ranges = closure_ranges(hands) if ranges is None else ranges
    first = _first_exceeding(from_first, hands, ranges, delta, 0)
    last = _first_exceeding(from_last, hands, ranges, delta, -1)
    if first is None or last is None or last < first:
        return ActivePart(0, n, False)
    before = np.flatnonzero(still[:first])
    after = np.flatnonzero(still[last + 1:])
    start = int(before[-1]) + 1 if before.size else 0
    stop = last + 1 + int(after[0]) if after.size else n
    return ActivePart(start, stop, True)


def runs(mask: np.ndarray) -> np.ndarray:
    """``(k, 2)`` array of the ``[start, stop)`` sample ranges where ``mask`` is True."""
    padded = np.r_[False, np.asarray(mask, dtype=bool), False]
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return edges.reshape(-1, 2)
