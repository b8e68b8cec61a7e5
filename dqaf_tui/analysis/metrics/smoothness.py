"""Motion smoothness: the log dimensionless jerk (LDLJ) of the arm joint trajectory.

Paper convention, larger = jerkier (minus the LDLJ of Balasubramanian et al. 2015)::

    LDLJ = ln( T^3 / v_max^2 * integral ||x'''(t)||^2 dt )

over a window of samples ``[start, stop)``: ``x`` the arm joint positions, by default
the **command** (``MetricConfig.ldlj_source``: what the operator produced; the measured
state has been filtered by the robot's own controller), ``T = t[stop-1] - t[start] +
dt`` the window's duration, ``v_max`` the peak of the speed ``||x'(t)||`` in it and the
integral the sum of ``||x'''||^2 dt`` over its samples. Hand dimensions never count.

Derivatives are Savitzky-Golay derivative filters of polynomial order 3 (numpy least
squares, no scipy.signal), computed once over the whole episode; segments read them,
so a segment has no edge effects of its own. The window is the shortest odd length
whose smoothing response falls 3 dB below unity at or under
``fc = min(smoothing_cutoff_hz, 0.4 fs)``: with the default 10 Hz, 5 samples at
30 Hz (-3 dB at 7 Hz; the recorder has already applied its 4-tap moving filter),
7 at 60 Hz, 11 at 100 Hz. At 30 Hz the jerk filter keeps 75 % of the true jerk at
5 Hz and 47 % at 8 Hz (tremor), and nulls the step-to-step alternation at the
Nyquist frequency that is most of the recorded command's raw jerk. The first and
last half-windows use the derivatives of the polynomial fitted to the first and last
full window (no padding).

The LDLJ is undefined (None) for a window shorter than the filter, with a peak speed
below ``ldlj_min_peak_speed`` (no motion to judge), or with no measurable jerk.
Reference: the speed profile ``exp(-5 t^2)`` on ``[-1, 1)`` at 100 Hz gives 5.810
(standard LDLJ -5.816).
"""

from __future__ import annotations

import math
from functools import lru_cache
from types import MappingProxyType

import numpy as np
from numpy.lib.stride_tricks import as_strided

from dqaf_tui.analysis.metrics.inputs import MetricInput, MetricTexts, StepEvidence

ORDER = 3
#: Below this dimensionless jerk the motion has no measurable jerk (ln would be < -13.8).
_MIN_DIMLESS_JERK = 1e-6


@lru_cache(maxsize=64)
def savgol_matrices(window: int, order: int, deriv: int
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Savitzky-Golay coefficients for the ``deriv``-th derivative, in sample units.

    Returns ``(centre, head, tail)``: ``centre`` (w,) gives the derivative at the middle
    of a window; ``head`` (h, w) at the first ``h = w // 2`` samples from the first
    window's fit; ``tail`` (h, w) at the last ``h`` samples from the last window's fit.
    The fit is ``c = pinv(V) y`` with ``V`` the Vandermonde matrix of ``-h..h``; the
    derivative at ``z`` is ``sum_k k!/(k-d)! z^(k-d) c_k``. Divide by ``dt^deriv``.
    """
    if window % 2 == 0 or window < order + 1:
        raise ValueError(f"window must be odd and > order, got {window} for order {order}")
    h = window // 2
    x = np.arange(-h, h + 1, dtype=np.float64)
    pinv = np.linalg.pinv(np.vander(x, order + 1, increasing=True))
    k = np.arange(order + 1)
    fac = np.array([math.perm(int(kk), deriv) for kk in k], dtype=np.float64)
    power = np.clip(k - deriv, 0, None)

    def at(z: np.ndarray) -> np.ndarray:
        basis = np.where(k >= deriv, z[:, None] ** power, 0.0) * fac
        return basis @ pinv

    out = (at(np.zeros(1))[0], at(x[:h]), at(x[h + 1:]))
    for a in out:
        a.setflags(write=False)
    return out


def savgol(x: np.ndarray, window: int, order: int, deriv: int, dt: float) -> np.ndarray:
    """``deriv``-th time derivative of every column of ``x`` (N, A); needs ``N >= window``."""
    centre, head, tail = savgol_matrices(window, order, deriv)
    n, h = x.shape[0], window // 2
    out = np.empty_like(x, dtype=np.float64)
    out[h:n - h] = _windows(x, window) @ centre
    out[:h] = head @ x[:window]
    out[n - h:] = tail @ x[n - window:]
    return out / dt**deriv


def _windows(x: np.ndarray, window: int) -> np.ndarray:
    """``sliding_window_view(x, window, axis=0)``: the same read-only view (N - window +
    1, A, window), the same strides, made without that function's checks (a fifth of
    ``savgol``'s time on 15 s episodes)."""
    s0 = x.strides[0]
    return as_strided(x, shape=(x.shape[0] - window + 1, *x.shape[1:], window),
                      strides=(s0, *x.strides[1:], s0), writeable=False)


@lru_cache(maxsize=64)
def smoother_window(fs: float, cutoff_hz: float, order: int = ORDER) -> int:
    """Shortest odd window (> order + 1) whose SG smoothing gain is below ``1/sqrt(2)``
    at some frequency at or under ``min(cutoff_hz, 0.4 fs)``, i.e. the -3 dB point."""
    fc = min(cutoff_hz, 0.4 * fs)
    f = np.linspace(0.0, fc, 256)
    w = order + 2 if (order + 2) % 2 else order + 3
    while True:
        centre = savgol_matrices(w, order, 0)[0]
        lags = np.arange(w) - w // 2
        gain = np.abs(np.exp(-2j * np.pi * np.outer(f / fs, lags)) @ centre)
        if (gain < 2**-0.5).any() or w > 4 * fs:
            return w
        w += 2


class Ldlj:
    """LDLJ of the arm trajectory (see the module docstring).

    Defaults (uncalibrated, for 30 Hz G1 commands): episode 21.0, segment 15.0. The
    12 real G1 pick episodes score 18.8..21.4 over the episode (13-17 s; the value
    grows with duration and the number of submovements) and their 2.5 s segments
    P50 13.8, P95 14.8, max 15.2; 3 s of 6 Hz, 0.01 rad tremor on three right-arm
    joints lifts its segment to 15.4..16.1. The recorder's step-to-step alternation
    near the Nyquist frequency is most of the raw jerk, hence the values well above
    the 5.32 = ln(204.8) of one minimum-jerk reach, the smoothest rest-to-rest motion
    and the threshold floor. Spread floor 1.0: a factor e = 2.7 in jerk. Values
    depend on the sampling rate (the filter changes with it): calibrate per task.

    Median margin 1.0: a calibrated threshold lies at least a factor e in jerk above
    the experts' median segment. Smooth experts have a tight distribution (the 5
    smoothest real episodes: segment P50 13.6, P95 14.3), while clean takes of other
    operators reach 14.4-15.2 in a few segments; a P95 that close to the median would
    make every operator a little jerkier than the experts "jerky again and again".

    Evidence: ``jerk_sq`` = squared jerk norm (rad^2/s^6) and ``speed`` = speed norm
    (rad/s); scalar ``window`` (filter length, samples).
    """

    name = "ldlj"
    unit = "ln(dimensionless jerk)"
    default_threshold = MappingProxyType({"episode": 21.0, "segment": 15.0})
    threshold_floor = MappingProxyType({"episode": 5.32, "segment": 5.32})
    spread_floor = MappingProxyType({"episode": 1.0, "segment": 1.0})
    median_margin = 1.0
    texts = MetricTexts.of("jerk ldlj", "the arm motion is jerky",
                           "smooth, smoothly, steady, steadily, slow, slowly, jerk, jerky, "
                           "jolt, jolts, speed, continuous, gentle, gently")
    weight = 1.0

    def steps(self, inp: MetricInput) -> StepEvidence:
        n = inp.n
        x = inp.arm_cmd if inp.config.ldlj_source == "command" else inp.arm_state
        w = smoother_window(inp.fps, inp.config.smoothing_cutoff_hz)
        ev = StepEvidence(self.name, {"jerk_sq": np.zeros(n), "speed": np.zeros(n)},
                          excluded=list(inp.excluded), scalars={"window": float(w)})
        if x.shape[1] == 0:
            ev.notes.append("no arm dimension: LDLJ undefined")
        elif n < w:
            ev.notes.append(f"{n} samples, fewer than the {w}-sample smoothing filter: "
                            "LDLJ undefined")
        else:
            d1 = savgol(x, w, ORDER, 1, inp.dt)
            d3 = savgol(x, w, ORDER, 3, inp.dt)
            ev.arrays["speed"] = np.sqrt(np.einsum("ij,ij->i", d1, d1))
            ev.arrays["jerk_sq"] = np.einsum("ij,ij->i", d3, d3)
            ev.scalars["defined"] = 1.0
            if ev.arrays["speed"].max() < inp.config.ldlj_min_peak_speed:
                ev.notes.append("the arms never move faster than "
                                f"{inp.config.ldlj_min_peak_speed} rad/s: LDLJ undefined")
        return ev

    def window(self, inp: MetricInput, ev: StepEvidence, start: int, stop: int
               ) -> float | None:
        if not ev.scalars.get("defined") or stop - start < ev.scalars["window"]:
            return None
        v_max = float(ev.arrays["speed"][start:stop].max())
        if v_max < inp.config.ldlj_min_peak_speed:
            return None
        duration = inp.duration(start, stop)
        integral = float(ev.arrays["jerk_sq"][start:stop].sum()) * inp.dt
        dimless = duration**3 / v_max**2 * integral
        if not math.isfinite(dimless) or dimless < _MIN_DIMLESS_JERK:
            return None
        return math.log(dimless)
