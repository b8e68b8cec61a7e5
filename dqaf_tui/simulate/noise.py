"""Band-limited noise: the operator's tremor and slow drift, the sensors' jitter.

A teleoperator's hand never holds perfectly still, but it does not jump from one
frame to the next either: its wobble is low-pass. Here it is white Gaussian noise
convolved with a Gaussian kernel of standard deviation ``corr_time`` seconds,

    n(t) = rms * (w * g)(t) / ||g||_2,   g(k) = exp(-k^2 / (2 sigma^2)),  sigma = corr_time * fps

(the division by ``||g||_2`` restores unit variance), so its speed is about
``rms / (sqrt(2) * corr_time)`` per dimension: small against a reach, yet not zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def smooth_noise(rng: np.random.Generator, n: int, dims: int, fps: float, rms: float,
                 corr_time: float) -> np.ndarray:
    """(n, dims) low-pass Gaussian noise of standard deviation ``rms`` (see module)."""
    if n <= 0 or dims <= 0 or rms == 0.0:
        return np.zeros((max(n, 0), max(dims, 0)))
    sigma = max(corr_time * fps, 1e-3)
    half = max(int(np.ceil(4.0 * sigma)), 1)
    k = np.arange(-half, half + 1, dtype=np.float64)
    g = np.exp(-0.5 * (k / sigma) ** 2)
    g /= np.sqrt(np.sum(g * g))
    white = rng.normal(0.0, 1.0, (n + 2 * half, dims))
    out = np.empty((n, dims))
    for d in range(dims):
        out[:, d] = np.convolve(white[:, d], g, mode="valid")
    return rms * out


@dataclass(frozen=True)
class Wobble:
    """RMS (rad) of the three bands of an operator's unsteadiness.

    ``jitter``: hand-tracking jitter of the XR headset, correlation 0.04 s;
    ``tremor``: physiological hand tremor and corrections, 0.12 s; ``drift``: 1.0 s.
    """

    jitter: float
    tremor: float
    drift: float

    def scaled(self, f: float) -> Wobble:
        return Wobble(self.jitter * f, self.tremor * f, self.drift * f)


def wobble(rng: np.random.Generator, n: int, dims: int, fps: float, w: Wobble) -> np.ndarray:
    """(n, dims) sum of the three bands of ``w``, each from :func:`smooth_noise`."""
    return (smooth_noise(rng, n, dims, fps, w.jitter, 0.04)
            + smooth_noise(rng, n, dims, fps, w.tremor, 0.12)
            + smooth_noise(rng, n, dims, fps, w.drift, 1.0))
