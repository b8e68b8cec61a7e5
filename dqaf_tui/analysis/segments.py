"""Segments, per-segment statuses and the R3 rule that turns exceedances into errors.

Segmentation: windows of ``seconds`` (default 2.5 s) from the first sample; a last
window shorter than half a segment merges into its neighbour.

Status of metric k in segment j with threshold ``theta`` (``method.md``):

- ``exceed``: ``m > theta``
- ``near``: not exceed and ``(theta - m) / max(|theta|, eps) <= nu`` (``nu = 0.1``)
- ``ok`` otherwise (and for undefined values).

R3 (robustness to transients), per metric: the exceeding segments form runs of
consecutive segments. A run is **major** when it spans 2+ segments, or when its segment
lies beyond the threshold by more than the metric's spread (subscore 0 there: a real
event, not a transient). An isolated, marginal exceed is **minor**, unless the metric
exceeds in 3+ segments of the episode: then the isolated exceeds together are one
**major** run (repeated). One run is one error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from dqaf_tui.report import Severity, Status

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


def statuses(values: np.ndarray, theta: float, nu: float = 0.1) -> list[Status]:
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
    """Consecutive segments of one metric with one non-ok status (one evidence item,
    at most one error)."""

    metric: str
    status: Literal["exceed", "near"]
    segments: tuple[int, ...]
    peak: float                 # worst value in the run
    severity: Severity          # a near-only run is a minor risk, not an error
    reason: str

    @property
    def is_error(self) -> bool:
        return self.status == "exceed"


def runs(metric: str, values: np.ndarray, status: Sequence[str], theta: float,
         spread: float) -> list[Run]:
    """Group consecutive segments of one status into runs and apply R3 (module docstring).

    A run holds consecutive segments of one status: a 6 s stall over three exceeding
    segments is one item. ``near`` neighbours of an exceeding run stay separate risks,
    so that a violation's window is where the metric was over its threshold (with the
    10 % band, a log-scale metric is ``near`` in much of a normal episode). Isolated
    marginal exceedances that recur (3+ exceeding segments in the episode) are merged
    into one major run: the recurrence is one error, not one per segment.
    """
    v = np.asarray(values, dtype=np.float64)
    groups: list[list[int]] = []
    for j, s in enumerate(status):
        if s == "ok":
            continue
        if groups and groups[-1][-1] == j - 1 and status[groups[-1][-1]] == s:
            groups[-1].append(j)
        else:
            groups.append([j])
    n_exceed = sum(1 for s in status if s == "exceed")
    out: list[Run] = []
    isolated: list[int] = []
    for segs in groups:
        peak = float(np.nanmax(v[segs]))
        if status[segs[0]] != "exceed":
            out.append(Run(metric, "near", tuple(segs), peak, "minor", "near the threshold"))
        elif len(segs) >= 2:
            out.append(Run(metric, "exceed", tuple(segs), peak, "major",
                           f"{len(segs)} consecutive segments over the threshold"))
        elif peak > theta + spread:
            out.append(Run(metric, "exceed", tuple(segs), peak, "major",
                           "beyond the threshold by more than the experts' spread"))
        else:
            isolated.append(segs[0])
    if isolated and n_exceed >= 3:
        out.append(Run(metric, "exceed", tuple(isolated), float(np.nanmax(v[isolated])),
                       "major", f"over the threshold again and again ({n_exceed} segments "
                       "of the episode)"))
    else:
        out += [Run(metric, "exceed", (j,), float(v[j]), "minor",
                    "isolated, marginal exceedance") for j in isolated]
    return sorted(out, key=lambda r: r.segments[0])
