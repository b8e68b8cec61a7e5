"""Per-episode statistics of the exported frames, as LeRobot computes them
(``lerobot/datasets/compute_stats.py``).

- A vector feature (N, D) (or a scalar column (N,)): per dimension ``min``, ``max``,
  ``mean``, ``std`` (population, ``sqrt(mean(x^2) - mean(x)^2)`` clipped at 0) and
  ``count = [N]``; for v3.0 also the quantiles ``q01, q10, q50, q90, q99``, estimated
  as LeRobot does (:func:`histogram_quantiles`): a 5000-bin histogram per dimension
  over ``[min - 1e-10, max + 1e-10]`` (in the values' own dtype, so float32 data gets
  float32 bounds), the quantile ``q`` found at ``q * N`` in the cumulative counts and
  interpolated linearly within its bin.
- An image/video feature: a sample of the episode's frames (:func:`sample_indices`:
  ``k = max(min(N, 100), min(int(N ** 0.75), 10000))`` frames evenly spread), each
  downsampled by an integer stride when its longer side is 300 px or more
  (stride = ``int(side / 150)``, over the longer side), as RGB; statistics per channel
  over every pixel of the sample, divided by 255, each of shape (3, 1, 1);
  ``count = [k]``.
- :func:`aggregate` merges episodes into the dataset's ``meta/stats.json``: min of
  mins, max of maxes, count-weighted means, the pooled variance
  ``sum(c_i (s_i^2 + (m_i - m)^2)) / sum(c_i)``, count-weighted quantiles.

All values are float64 computed from the float32 values written (images: uint8), and
returned as nested lists, so their JSON and parquet forms are reproducible.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)
BASIC_KEYS = ("min", "max", "mean", "std", "count")

Stats = dict[str, Any]


def vector_stats(values: np.ndarray, quantiles: bool) -> Stats:
    """Statistics of (N, D) or (N,) values over the first axis (module docstring)."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    mean = x.mean(axis=0)
    out: Stats = {"min": x.min(axis=0).tolist(), "max": x.max(axis=0).tolist(),
                  "mean": mean.tolist(),
                  "std": np.sqrt(np.maximum(0.0, (x * x).mean(axis=0) - mean * mean)).tolist(),
                  "count": [int(x.shape[0])]}
    if quantiles:
        raw = np.asarray(values)
        qs = histogram_quantiles(raw[:, None] if raw.ndim == 1 else raw)
        for key, q in zip(QUANTILE_KEYS, qs, strict=True):
            out[key] = q.tolist()
    return out


BINS = 5000


def _quantile(hist: np.ndarray, edges: np.ndarray, target: float) -> float:
    cum = np.cumsum(hist)
    i = int(np.searchsorted(cum, target))
    if i == 0:
        return float(edges[0])
    if i >= len(cum):
        return float(edges[-1])
    before = float(cum[i - 1])
    inside = float(cum[i]) - before
    if inside == 0:
        return float(edges[i])
    return float(edges[i] + (target - before) / inside * (edges[i + 1] - edges[i]))


def histogram_quantiles(x: np.ndarray) -> list[np.ndarray]:
    """LeRobot's quantile estimates of (N, D) values, one (D,) array per quantile of
    :data:`QUANTILES` (module docstring)."""
    n = x.shape[0]
    lo, hi = x.min(axis=0), x.max(axis=0)
    out = [np.zeros(x.shape[1]) for _ in QUANTILES]
    for d in range(x.shape[1]):
        edges = np.linspace(lo[d] - 1e-10, hi[d] + 1e-10, BINS + 1)
        hist, _ = np.histogram(x[:, d], bins=edges)
        for k, q in enumerate(QUANTILES):
            out[k][d] = _quantile(hist, edges, q * n)
    return out


def sample_indices(n: int) -> list[int]:
    """The frames of an ``n``-frame episode whose images enter the statistics."""
    if n <= 0:
        return []
    k = max(min(n, 100), min(int(n ** 0.75), 10_000))
    return np.round(np.linspace(0, n - 1, k)).astype(int).tolist()


def downsample(rgb: np.ndarray) -> np.ndarray:
    """An (H, W, 3) image strided as LeRobot's ``auto_downsample_height_width``."""
    h, w = rgb.shape[:2]
    if max(h, w) < 300:
        return rgb
    step = int(w / 150) if w > h else int(h / 150)
    return rgb[::step, ::step]


def image_stats(samples: Sequence[np.ndarray], quantiles: bool) -> Stats:
    """Per-channel statistics of sampled RGB uint8 images (already downsampled)."""
    if not samples:
        raise ValueError("no image sampled")
    pixels = np.concatenate([s.reshape(-1, 3) for s in samples]).astype(np.float64)
    st = vector_stats(pixels, quantiles)
    out: Stats = {}
    for key, v in st.items():
        out[key] = [len(samples)] if key == "count" else \
            [[[float(c) / 255.0]] for c in v]
    return out


def _arr(v: Any) -> np.ndarray:
    return np.asarray(v, dtype=np.float64)


def aggregate(per_episode: Sequence[dict[str, Stats]]) -> dict[str, Stats]:
    """The dataset's statistics from its episodes' (module docstring)."""
    out: dict[str, Stats] = {}
    keys = sorted({k for st in per_episode for k in st})
    for key in keys:
        items = [st[key] for st in per_episode if key in st]
        counts = np.asarray([it["count"][0] for it in items], dtype=np.float64)
        means = np.stack([_arr(it["mean"]) for it in items])
        w = counts.reshape((-1,) + (1,) * (means.ndim - 1))
        total = float(counts.sum())
        mean = (means * w).sum(axis=0) / total
        var = ((np.stack([_arr(it["std"]) for it in items]) ** 2 + (means - mean) ** 2)
               * w).sum(axis=0) / total
        agg: Stats = {"min": np.min(np.stack([_arr(it["min"]) for it in items]), axis=0).tolist(),
                      "max": np.max(np.stack([_arr(it["max"]) for it in items]), axis=0).tolist(),
                      "mean": mean.tolist(), "std": np.sqrt(var).tolist(),
                      "count": [int(total)]}
        for q in QUANTILE_KEYS:
            if all(q in it for it in items):
                agg[q] = ((np.stack([_arr(it[q]) for it in items]) * w).sum(axis=0)
                          / total).tolist()
        out[key] = agg
    return out
