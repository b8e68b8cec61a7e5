"""Stalling: the static fraction of the arm command.

The paper's ``||a_t|| < theta`` never fires for absolute joint-position commands (their
norm is never near zero), so this uses the command *speed* over the arm dimensions::

    v_t = || (d/dt) a_t ||  over static_window_s        (rad/s, norm over arm dims)
    u_t = || (d/dt) a_t ||  over static_fast_window_s
    theta_static = max(static_floor, k * P95(v over the whole episode))
    still_t  = v_t < theta_static  and  u_t < static_fast_factor * theta_static
    static_t = still_t  inside the active part [a, b) (``idle_ends.py``), in a run of
               consecutive still steps lasting at least ``static_min_run_s``
    f_static(window)  = (1 / n) * sum over the window's n steps of static_t
    f_static(episode) = (1 / (b - a)) * sum over the active part of static_t

``d/dt a_t`` over a span is the slope of a local linear least-squares fit (a
Savitzky-Golay first-derivative filter of order 1; the first and last half-spans take
the slope of the first and last full span): a weighted mean of the finite differences
``(a_t - a_{t-1}) / dt`` with parabolic weights. The 1 s span (31 samples at 30 Hz)
is what tells a held pose from motion: the recorder's tracking drift wanders back and
forth and nearly cancels over 1 s (real G1 idle arm: ~0.07 rad/s step to step, ~0.025
rad/s over 1 s), deliberate motion does not. The same span also averages away
oscillations faster than ~0.7 Hz, so the 0.2 s speed ``u`` (7 samples) must be low too:
shaking or wiping at 1-2 Hz is not a stall. On the real episodes the second condition
changes nothing for drift (a factor 4 above the threshold).

``theta_static`` is computed once over the whole episode and used for every window, so
a segment is judged against the episode's own motion; the absolute floor catches an
episode that is static throughout (its P95 is drift only).

**Hesitation, not stillness.** Standing still before the first and after the last
deliberate motion is an idle end (lead-in, lead-out: reported on their own, never a
hesitation). Inside the active part only a continuous still run of
``static_min_run_s`` or more (default 1 s, calibrated from the experts' longest still
runs) is a hesitation: on the 12 real G1 pick episodes the still runs inside the task
last 0.1-0.6 s (a grasp settling), while a stall lasts seconds. An episode without any
deliberate motion is active throughout, so a take that never moves is all hesitation.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from dqaf_tui.analysis.metrics.idle_ends import active_part, runs
from dqaf_tui.analysis.metrics.inputs import MetricInput, MetricTexts, StepEvidence
from dqaf_tui.analysis.metrics.smoothness import savgol


def _speed(x: np.ndarray, window: int, dt: float) -> np.ndarray:
    """Norm over columns of the local linear slope of ``x`` (N, A) over ``window``."""
    d1 = savgol(x, window, 1, 1, dt)
    return np.sqrt(np.einsum("ij,ij->i", d1, d1))


def static_window(fps: float, seconds: float) -> int:
    """Odd number of samples spanning about ``seconds`` (at least 3)."""
    w = max(3, round(seconds * fps))
    return w if w % 2 else w + 1


class StaticFraction:
    """Fraction of steps without commanded arm motion (see the module docstring).

    Defaults (uncalibrated): episode 0.3, segment 0.8. Clean real G1 pick episodes
    have no hesitation at all (every still run inside the task is under 1 s), so their
    experts' P95 is 0 and says nothing: the floors carry the physical meaning instead.
    Segment floor 0.5: a hesitation covers more than half the segment (over 1.25 s of
    2.5 s); with the segment spread floor 0.4 one segment is a major error only when
    it is still over 90 % of the time, and otherwise two exceeding segments in a row
    are, which takes a hesitation of about 3 s or more (a 6 s stall fills two or three
    segments at 1.0). Episode floor 0.15 (spread 0.15): 15 % of the active part spent
    in hesitations, e.g. 2 s in a 13 s take.

    Evidence: ``static`` (N,) bool (hesitation steps), ``still`` (N,) bool (every
    still step, idle ends included), ``active`` (N,) bool, ``speed`` (N,) and
    ``fast_speed`` (N,) rad/s (1 s and 0.2 s spans); scalars ``theta_static``,
    ``p95_speed``, ``window`` (samples), ``active_start`` and ``active_stop``
    (samples), ``lead_in_s``, ``lead_out_s``, ``moved`` (1 when the episode has a
    deliberate motion), ``longest_still_s`` (the longest still run inside the active
    part, whatever its length: what calibration reads) and ``min_run_s``.
    """

    name = "static_fraction"
    unit = "fraction of steps"
    default_threshold = MappingProxyType({"episode": 0.3, "segment": 0.8})
    threshold_floor = MappingProxyType({"episode": 0.15, "segment": 0.5})
    spread_floor = MappingProxyType({"episode": 0.15, "segment": 0.4})
    median_margin = 0.0
    texts = MetricTexts.of("pauses", "the arms stopped moving",
                           "pause, pauses, hesitate, still, wait, waiting, idle, keep moving, "
                           "stop moving, do not stop")
    weight = 1.0

    def steps(self, inp: MetricInput) -> StepEvidence:
        n, cfg = inp.n, inp.config
        w = static_window(inp.fps, cfg.static_window_s)
        ev = StepEvidence(self.name, {"static": np.zeros(n, dtype=bool),
                                      "still": np.zeros(n, dtype=bool),
                                      "active": np.ones(n, dtype=bool), "speed": np.zeros(n),
                                      "fast_speed": np.zeros(n)},
                          excluded=list(inp.excluded),
                          scalars={"window": float(w), "active_start": 0.0,
                                   "active_stop": float(n), "lead_in_s": 0.0,
                                   "lead_out_s": 0.0, "moved": 0.0, "longest_still_s": 0.0,
                                   "min_run_s": cfg.static_min_run_s})
        if inp.arm_cmd.shape[1] == 0:
            ev.notes.append("no arm dimension: static fraction undefined")
            return ev
        if n < w:
            ev.notes.append(f"{n} samples, fewer than the {w}-sample speed window: "
                            "static fraction undefined")
            return ev
        speed = _speed(inp.arm_cmd, w, inp.dt)
        fast = _speed(inp.arm_cmd, min(w, static_window(inp.fps, cfg.static_fast_window_s)),
                      inp.dt)
        p95 = float(np.percentile(speed, 95.0))
        theta = max(cfg.static_floor, cfg.static_fraction_of_p95 * p95)
        still = (speed < theta) & (fast < cfg.static_fast_factor * theta)
        part = active_part(inp.arm_cmd, inp.hands, still, inp.closure_ranges())
        active = part.mask(n)
        inside = runs(still & active)
        lengths = inside[:, 1] - inside[:, 0]
        min_run = max(1, round(cfg.static_min_run_s * inp.fps))
        static = np.zeros(n, dtype=bool)
        for a, b in inside[lengths >= min_run]:
            static[a:b] = True
        ev.arrays.update(speed=speed, fast_speed=fast, still=still, active=active,
                         static=static)
        ev.scalars.update(
            defined=1.0, theta_static=theta, p95_speed=p95, moved=float(part.moved),
            active_start=float(part.start), active_stop=float(part.stop),
            lead_in_s=inp.duration(0, part.start), lead_out_s=inp.duration(part.stop, n),
            longest_still_s=float(lengths.max()) / inp.fps if lengths.size else 0.0)
        return ev

    def window(self, inp: MetricInput, ev: StepEvidence, start: int, stop: int
               ) -> float | None:
        """Hesitation steps over the window's steps; over the whole episode, over the
        active part's steps (the idle ends are not part of the task)."""
        if not ev.scalars.get("defined") or stop <= start:
            return None
        hesitating = float(np.count_nonzero(ev.arrays["static"][start:stop]))
        if start == 0 and stop == inp.n:
            return hesitating / max(1.0, ev.scalars["active_stop"] - ev.scalars["active_start"])
        return hesitating / (stop - start)
