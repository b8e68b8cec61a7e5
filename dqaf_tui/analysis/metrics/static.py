"""Stalling: the static fraction of the arm command.

The paper's ``||a_t|| < theta`` never fires for absolute joint-position commands (their
norm is never near zero), so this uses the command *speed* over the arm dimensions::

    v_t = || (d/dt) a_t ||  over static_window_s        (rad/s, norm over arm dims)
    u_t = || (d/dt) a_t ||  over static_fast_window_s
    theta_static = max(static_floor, k * P95(v over the whole episode))
    static_t = v_t < theta_static  and  u_t < static_fast_factor * theta_static
    f_static(window) = (1 / n) * sum over the window's n steps of static_t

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
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from dqaf_tui.analysis.metrics.inputs import MetricInput, StepEvidence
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
    score 0.0..0.23 over the episode (pauses at the start and the end; one of 59
    clean 2.5 s segments is static throughout, P95 0.55); with a 6 s stall of real
    idle-arm drift injected they score 0.19..0.62 (median 0.46), the stall's first
    segment 0.31..0.95 and its second 0.56..1.0 (1.0 in 10 of 12). So a segment
    exceeds when it is nearly all static, and two in a row (a 5 s stall) make a major
    error. Threshold and spread floors 0.1.

    Evidence: ``static`` (N,) bool, ``speed`` (N,) and ``fast_speed`` (N,) rad/s (1 s
    and 0.2 s spans); scalars ``theta_static``, ``p95_speed``, ``window`` (samples).
    """

    name = "static_fraction"
    unit = "fraction of steps"
    default_threshold = MappingProxyType({"episode": 0.3, "segment": 0.8})
    threshold_floor = 0.1
    spread_floor = 0.1

    def steps(self, inp: MetricInput) -> StepEvidence:
        n, cfg = inp.n, inp.config
        w = static_window(inp.fps, cfg.static_window_s)
        ev = StepEvidence(self.name, {"static": np.zeros(n, dtype=bool), "speed": np.zeros(n),
                                      "fast_speed": np.zeros(n)},
                          excluded=list(inp.excluded), scalars={"window": float(w)})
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
        ev.arrays.update(speed=speed, fast_speed=fast,
                         static=(speed < theta) & (fast < cfg.static_fast_factor * theta))
        ev.scalars.update(defined=1.0, theta_static=theta, p95_speed=p95)
        return ev

    def window(self, inp: MetricInput, ev: StepEvidence, start: int, stop: int
               ) -> float | None:
        if not ev.scalars.get("defined") or stop <= start:
            return None
        return float(np.count_nonzero(ev.arrays["static"][start:stop])) / (stop - start)
