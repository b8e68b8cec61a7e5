"""Action range saturation: how often the arm command sits at a joint limit.

For each valid arm dimension ``i`` with URDF bounds ``[l_i, u_i]`` (from the robot
profile, never from the episode) and margin ``delta_i = m (u_i - l_i)``, ``m`` =
``saturation_margin`` (2 %)::

    z_{t,i} = 1{ a_{t,i} <= l_i + delta_i  or  a_{t,i} >= u_i - delta_i }
    s(window) = (1 / |V|) sum_{i in V} (1 / n) sum_{t in window} z_{t,i}
              = (1 / n) sum_{t in window} fraction_t,   fraction_t = mean_{i in V} z_{t,i}

Valid dimensions ``V``: arm joints with known bounds whose command moves during the
episode. A dimension without bounds, or constant (peak-to-peak below 1e-6 rad, such
as a joint the retargeting never drives), is excluded and listed; a constant command
*at* a bound is kept, because a joint pinned at its limit all along is the very
thing this metric reports. Hands are not included: a hand resting at its open limit
is its normal state.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType

import numpy as np

from dqaf_tui.analysis.metrics.inputs import MetricInput, MetricTexts, StepEvidence

#: A dimension whose command varies by less than this (rad) is constant.
CONSTANT_TOL = 1e-6


class Saturation:
    """Action range saturation (see the module docstring).

    Defaults (uncalibrated): episode 0.02, segment 0.05. Well-driven G1 commands stay
    clear of the limits (the 12 real pick episodes score 0 everywhere), so 2 % of the
    dimension-steps of an episode is already unusual; a 2.5 s segment with one of 14
    joints pinned for 70 % of it scores 0.05, for all of it 1/14 = 0.071 (exceed), and
    two joints pinned throughout (0.14) are more than one spread (0.05) beyond.
    Threshold floor 0.01 (one of 14 joints within its margin for a third of a second
    of a 2.5 s segment: a brief touch stays under it) and spread floor 0.05, so that
    experts who never touch a limit do not make every brief contact a violation.

    Evidence: ``saturated`` (N,) bool, any valid dimension near a bound; ``fraction``
    (N,) fraction of valid dimensions near a bound; scalar ``valid_dims``. Which joints
    were at a limit in a window: :func:`joints_at_limits`.
    """

    name = "action_saturation"
    unit = "fraction of dimension-steps"
    default_threshold = MappingProxyType({"episode": 0.02, "segment": 0.05})
    threshold_floor = MappingProxyType({"episode": 0.01, "segment": 0.01})
    spread_floor = MappingProxyType({"episode": 0.05, "segment": 0.05})
    median_margin = 0.0
    texts = MetricTexts.of("saturation", "an arm is at its joint limits",
                           "limit, limits, stretch, stretched, range, closer, posture, "
                           "extend, reach")
    weight = 1.0

    def steps(self, inp: MetricInput) -> StepEvidence:
        n = inp.n
        ev = StepEvidence(self.name, {"saturated": np.zeros(n, dtype=bool),
                                      "fraction": np.zeros(n)}, excluded=list(inp.excluded))
        if n < 2:
            ev.scalars["valid_dims"] = 0.0
            ev.notes.append(f"{n} sample(s): saturation undefined")
            return ev
        known, near, valid = _at_bounds(inp)
        for j in np.flatnonzero(~known):
            ev.excluded.append(f"{inp.arm_names[j]}: no known position limits")
        for j in np.flatnonzero(known & ~valid):
            ev.excluded.append(f"{inp.arm_names[j]}: constant over the episode")
        ev.scalars["valid_dims"] = float(valid.sum())
        if not valid.any():
            ev.notes.append("no valid arm dimension: saturation undefined")
            return ev
        z = near[:, valid]
        ev.arrays["saturated"] = np.any(z, axis=1)  # numpy's stubs type z.any as maybe scalar
        ev.arrays["fraction"] = z.mean(axis=1)
        return ev

    def window(self, inp: MetricInput, ev: StepEvidence, start: int, stop: int
               ) -> float | None:
        if not ev.scalars.get("valid_dims") or stop <= start:
            return None
        return float(ev.arrays["fraction"][start:stop].mean())


def _at_bounds(inp: MetricInput) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(known, near, valid)``: the arm dimensions with known bounds (d,), each sample's
    dimensions within the margin of a bound (N, d), the valid dimensions ``V`` (d,)."""
    lo, hi = inp.arm_lower, inp.arm_upper
    known = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    cmd = inp.arm_cmd
    delta = inp.config.saturation_margin * np.where(known, hi - lo, 0.0)
    with np.errstate(invalid="ignore"):
        near = (cmd <= lo + delta) | (cmd >= hi - delta)
    near &= known
    constant = np.ptp(cmd, axis=0) < CONSTANT_TOL if len(cmd) else np.ones(len(lo), bool)
    return known, near, known & (~constant | near.all(axis=0))


def joints_at_limits(inp: MetricInput, spans: Sequence[tuple[int, int]]
                     ) -> list[tuple[str, float]]:
    """The valid arm joints within the margin of a bound in the sample ranges ``spans``
    (``[start, stop)`` each: a run's own segments, which need not be adjacent), each
    with the seconds it spent there (samples / fps), most first (ties by name)."""
    if inp.n < 2 or not spans:
        return []
    _known, near, valid = _at_bounds(inp)
    counts = np.zeros(near.shape[1], dtype=np.int64)
    for start, stop in spans:
        counts += near[max(0, start):max(0, stop)].sum(axis=0)
    out = [(inp.arm_names[j], float(counts[j]) / inp.fps)
           for j in np.flatnonzero(valid & (counts > 0))]
    return sorted(out, key=lambda js: (-js[1], js[0]))
