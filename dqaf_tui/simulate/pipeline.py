"""The stages between the operator's hand and the recording, and the robot's tracking.

xr_teleoperate (``g1.md``): the IK solution is bounded by the URDF joint limits, then
smoothed by a weighted moving filter, and this filtered command is what the recorder
stores as ``actions.*_arm.qpos``. The robot then tracks it; the measured positions are
``states.*_arm.qpos``.

- clamp: ``q = clip(q_ik, lower, upper)``;
- filter (``WeightedMovingFilter``, weights newest first ``w = [0.4, 0.3, 0.2, 0.1]``):
  ``y_t = sum_k w_k q_(t-k)``; until the window is full it passes the newest value;
- tracking: a first-order lag ``s_t = s_(t-1) + alpha (y_(t-1) - s_(t-1))`` with
  ``alpha = 1 - exp(-dt / tau)`` (one step of delay: the state lags the command), plus
  a constant per-joint offset (gravity sag) and white sensor noise.
"""

from __future__ import annotations

import numpy as np

RECORDER_WEIGHTS = (0.4, 0.3, 0.2, 0.1)


def clamp(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """The IK's bound: ``clip(q, lower, upper)`` per column."""
    return np.clip(q, lower, upper)


def moving_filter(q: np.ndarray, weights: tuple[float, ...] = RECORDER_WEIGHTS) -> np.ndarray:
    """``y_t = sum_k w_k q_(t-k)`` over rows (newest weight first); ``y_t = q_t`` while
    fewer than ``len(w)`` rows have arrived, as xr_teleoperate's filter does.

    (The original also skips an input identical to the previous one; with a moving,
    noisy operator that never happens, so it is not modelled.)
    """
    q = np.asarray(q, dtype=np.float64)
    out = q.copy()
    m = len(weights)
    if len(q) >= m:
        acc = np.zeros_like(q[m - 1:])
        for k, w in enumerate(weights):
            acc += w * q[m - 1 - k:len(q) - k]
        out[m - 1:] = acc
    return out


def filter_gain(freq: float, fps: float, weights: tuple[float, ...] = RECORDER_WEIGHTS,
                ) -> float:
    """Amplitude gain ``|sum_k w_k exp(-i 2 pi f k / fps)|`` of the filter at ``freq`` Hz."""
    k = np.arange(len(weights))
    return float(abs(np.sum(np.asarray(weights) * np.exp(-2j * np.pi * freq * k / fps))))


def first_order_lag(y: np.ndarray, fps: float, tau: float) -> np.ndarray:
    """``s_0 = y_0``, ``s_t = s_(t-1) + alpha (y_(t-1) - s_(t-1))``, ``alpha = 1 - e^(-dt/tau)``."""
    y = np.asarray(y, dtype=np.float64)
    alpha = 1.0 - np.exp(-1.0 / (fps * max(tau, 1e-6)))
    s = np.empty_like(y)
    if len(y) == 0:
        return s
    s[0] = y[0]
    for t in range(1, len(y)):
        s[t] = s[t - 1] + alpha * (y[t - 1] - s[t - 1])
    return s


def track(command: np.ndarray, fps: float, tau: float, rng: np.random.Generator,
          offset_std: float, noise_std: float, lower: np.ndarray | None = None,
          upper: np.ndarray | None = None) -> np.ndarray:
    """Measured positions of joints following ``command`` (N, D): lag + offset + noise,
    kept within the joint limits when they are given."""
    n, d = command.shape
    state = first_order_lag(command, fps, tau)
    state = state + rng.normal(0.0, offset_std, d) + rng.normal(0.0, noise_std, (n, d))
    if lower is not None and upper is not None:
        state = np.clip(state, lower, upper)
    return state
