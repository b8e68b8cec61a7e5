"""Segments, per-segment statuses and the R3 rule that turns exceedances into errors.

Segmentation: windows of ``seconds`` (default 2.5 s) from the first sample; a last
window shorter than half a segment merges into its neighbour.

Status of metric k in segment j with threshold ``theta`` (``method.md``):

- ``exceed``: ``m > theta``
- ``near``: not exceed and ``(theta - m) / max(|theta|, eps) <= nu`` (``nu = 0.1``)
- ``ok`` otherwise (and for undefined values).

R3 (robustness to transients), per metric: the exceeding segments form runs of
consecutive segments. A run is **major** when it spans 2+ segments, when the metric
exceeds in 3+ segments anywhere in the episode, or when one of its segments lies beyond
the threshold by more than the metric's spread (subscore 0 there: a real event, not a
transient). Otherwise (an isolated, marginal exceed) the run is **minor**. One run is
one error.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

EPS = 1e-9


@dataclass(frozen=True)
class Window:
    """Sample range ``[start, stop)`` and its time span ``[t_start, t_end)`` in seconds."""

    index: int
    start: int
    stop: int
    t_start: float
    t_end: float

    @property
    def mid(self) -> float:
        return 0.5 * (self.t_start + self.t_end)


def segment_windows(t: np.ndarray, fps: float, seconds: float = 2.5) -> list[Window]:
    """Split sample times into segments of ``seconds``; a short tail merges backwards.

    ``t_end`` of the last window is ``t[-1] + 1/fps`` (the end of its last sample).
    """
    n = len(t)
    if n == 0:
        return []
    t0 = float(t[0])
    end = float(t[-1]) + 1.0 / fps
    edges = list(np.arange(t0, end, seconds))
    if len(edges) > 1 and end - edges[-1] < 0.5 * seconds:
        edges.pop()
    edges.append(end)
    starts = np.searchsorted(t, edges[:-1], side="left")
    stops = np.searchsorted(t, edges[1:], side="left")
    stops[-1] = n
    out = []
    for j, (a, b) in enumerate(zip(starts, stops, strict=True)):
        out.append(Window(j, int(a), int(b), float(edges[j] - t0), float(edges[j + 1] - t0)))
    return out


def statuses(values: np.ndarray, theta: float, nu: float = 0.1) -> list[str]:
    """``ok``/``near``/``exceed`` per value (NaN -> ``ok``: nothing to judge)."""
    v = np.asarray(values, dtype=np.float64)
    out = np.full(v.shape, "ok", dtype=object)
    finite = np.isfinite(v)
    exceed = finite & (v > theta)
    near = finite & ~exceed & ((theta - v) / max(abs(theta), EPS) <= nu)
    out[near] = "near"
    out[exceed] = "exceed"
    return out.tolist()


@dataclass(frozen=True)
class Run:
    """Consecutive non-ok segments of one metric (one evidence item, at most one error)."""

    metric: str
    status: str                 # "exceed" if any segment exceeds, else "near"
    segments: tuple[int, ...]
    peak: float                 # worst value in the run
    severity: str               # "major" | "minor"; a near-only run is a minor risk, not an error
    reason: str

    @property
    def is_error(self) -> bool:
        return self.status == "exceed"


def runs(metric: str, values: np.ndarray, status: list[str], theta: float,
         spread: float) -> list[Run]:
    """Group consecutive non-ok segments into runs and apply R3 (module docstring).

    Adjacent ``near`` and ``exceed`` segments belong to one run, so a 6 s stall is one
    item; its severity is decided by its exceeding segments.
    """
    v = np.asarray(values, dtype=np.float64)
    groups: list[list[int]] = []
    for j, s in enumerate(status):
        if s == "ok":
            continue
        if groups and groups[-1][-1] == j - 1:
            groups[-1].append(j)
        else:
            groups.append([j])
    n_exceed = sum(1 for s in status if s == "exceed")
    out = []
    for segs in groups:
        peak = float(np.nanmax(v[segs]))
        exc = [j for j in segs if status[j] == "exceed"]
        if not exc:
            out.append(Run(metric, "near", tuple(segs), peak, "minor", "near the threshold"))
            continue
        longest = _longest_consecutive(exc)
        if longest >= 2:
            sev, why = "major", f"{longest} consecutive segments over the threshold"
        elif n_exceed >= 3:
            sev, why = "major", f"over the threshold in {n_exceed} segments of the episode"
        elif peak > theta + spread:
            sev, why = "major", "beyond the threshold by more than the experts' spread"
        else:
            sev, why = "minor", "isolated, marginal exceedance"
        out.append(Run(metric, "exceed", tuple(segs), peak, sev, why))
    return out


def _longest_consecutive(idx: list[int]) -> int:
    best = cur = 1
    for a, b in pairwise(idx):
        cur = cur + 1 if b == a + 1 else 1
        best = max(best, cur)
    return best
