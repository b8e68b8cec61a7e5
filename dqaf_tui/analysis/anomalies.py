"""Semantic anomalies derived deterministically from the semantic trace (``method.md``).

From the trace rows ``(t_k, p_k, i_k)`` (time, progress 0..100, subtask 1..L):

- ``backtracking``: the subtask index goes backwards, ``i_k < i_{k-1}``, with progress
  falling by at least ``backtrack_min_drop`` points (a guard against a boundary
  flicker of the estimate). The window runs from ``t_{k-1}`` to the last update still
  below the subtask left; ``value`` = progress points lost.
- ``progress_drop``: ``p_k <= P - drop_points`` on ``drop_updates`` or more consecutive
  updates, ``P`` the highest progress before them. Window from the last update before
  the drop to the last update still below; ``value`` = points lost. A drop that
  overlaps a backtracking window is the same regression: it is folded into that
  backtracking item (window union, larger value), so one regression is one error.
- ``stall``: consecutive update intervals with ``|p_{k+1} - p_k| < flat_points`` while
  the plan is not finished, extended into the neighbouring intervals by the still time
  their gain leaves, ``dt - gain / rate``, ``rate`` the progress rate of the interval
  beyond (past data only for the start). Flagged when the estimate reaches
  ``stall_seconds``; ``value`` = seconds stalled. A virtual row ``(0 s, 0, 1)`` precedes
  the trace, so an idle start counts.
  With the telemetry's view of the motion (:class:`Motion`), the stall is judged
  inside the active part only (standing still before the first and after the last
  deliberate motion is an idle end, not a stall): its window is clipped to the active
  part and must still last ``stall_seconds``. And a stall read from a kinematic trace
  alone must be one of the arms: they were still for at least ``stall_still_share``
  (half) of it. Flat kinematic progress while the arms keep moving is the alignment
  losing the reference (the pose-distance flag ``z_t`` says so), not a stall: on real
  takes at 0.8x the experts' pace it flagged 5-7 s "stalls" of arms in full motion.
- ``incomplete``: the last update is not ``subtask >= L and progress >=
  complete_progress`` (the same rule as ``score.plan_completed``); window from the last
  progress gain to the end; ``value`` = final progress.

All items: kind ``semantic``, status ``exceed``, severity ``major`` (``method.md``:
semantic anomalies are major errors), ``source`` the trace rows' source(s) in the
window, ``subtask`` the step where it happened. Items of one metric whose windows
overlap or are adjacent (at most one update interval apart: the median spacing of the
trace) are merged into one. Ids are placeholders ``S1, S2, ...`` in time order: the
pipeline renumbers all evidence (``evidence.number``).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dqaf_tui.analysis.score import PLAN_COMPLETE_PROGRESS
from dqaf_tui.report import Evidence, SemanticUpdate

EPS = 1e-6


@dataclass(frozen=True)
class AnomalyRules:
    """Thresholds of the trace rules (module docstring)."""

    drop_points: float = 10.0
    drop_updates: int = 2
    backtrack_min_drop: float = 2.0
    stall_seconds: float = 5.0
    stall_still_share: float = 0.5
    flat_points: float = 2.0
    complete_progress: float = PLAN_COMPLETE_PROGRESS


@dataclass(frozen=True)
class Motion:
    """The arms' motion as telemetry saw it: ``t`` (N,) seconds from the first sample,
    ``still`` (N,) bool per sample, and the active part ``[active_start, active_end]``
    (s) from the first to the last deliberate motion."""

    t: np.ndarray
    still: np.ndarray
    active_start: float
    active_end: float

    def still_share(self, a: float, b: float) -> float:
        """Share of the samples in ``[a, b)`` that are still (0 for an empty span)."""
        i, j = np.searchsorted(self.t, [a, b])
        return float(self.still[i:j].mean()) if j > i else 0.0


def _item(metric: str, trace: Sequence[SemanticUpdate], a: float, b: float, value: float,
          threshold: float | None, subtask: int | None, detail: str, duration: float) -> Evidence:
    a, b = max(0.0, min(a, duration)), max(0.0, min(b, duration))
    rows = [u for u in trace if a - EPS <= u.t <= b + EPS] or [trace[-1]]
    return Evidence(id="", kind="semantic", metric=metric, value=round(value, 3),
                    threshold=threshold, status="exceed", severity="major",
                    t_start=round(a, 3), t_end=round(max(a, b), 3), subtask=subtask,
                    source="+".join(sorted({u.source for u in rows})), detail=detail)


def _backtracking(tr: Sequence[SemanticUpdate], r: AnomalyRules, dur: float) -> list[Evidence]:
    out, k = [], 1
    while k < len(tr):
        prev, cur = tr[k - 1], tr[k]
        if cur.subtask < prev.subtask and prev.progress - cur.progress >= r.backtrack_min_drop:
            last = k
            while last + 1 < len(tr) and tr[last + 1].subtask < prev.subtask:
                last += 1
            low = min(u.progress for u in tr[k:last + 1])
            to = min(u.subtask for u in tr[k:last + 1])
            out.append(_item("backtracking", tr, prev.t, tr[last].t, prev.progress - low, None,
                             prev.subtask, f"went back from step {prev.subtask} to step {to}, "
                             f"progress {prev.progress:.0f} -> {low:.0f}", dur))
            k = last + 1
        else:
            k += 1
    return out


def _drops(tr: Sequence[SemanticUpdate], r: AnomalyRules, dur: float) -> list[Evidence]:
    out, k = [], 1
    while k < len(tr):
        peak = max(u.progress for u in tr[:k])
        if tr[k].progress > peak - r.drop_points:
            k += 1
            continue
        last = k
        while last + 1 < len(tr) and tr[last + 1].progress <= peak - r.drop_points:
            last += 1
        if last - k + 1 >= r.drop_updates:
            low = min(u.progress for u in tr[k:last + 1])
            out.append(_item("progress_drop", tr, tr[k - 1].t, tr[last].t, peak - low,
                             r.drop_points, tr[k - 1].subtask,
                             f"progress fell from {peak:.0f} to {low:.0f} and stayed "
                             f"{r.drop_points:.0f}+ points below for {last - k + 1} updates",
                             dur))
        k = last + 1
    return out


def _finished(u: SemanticUpdate, plan_len: int, r: AnomalyRules) -> bool:
    return u.progress >= r.complete_progress and (plan_len <= 0 or u.subtask >= plan_len)


def _stalls(tr: Sequence[SemanticUpdate], plan_len: int, r: AnomalyRules,
            dur: float, motion: Motion | None = None) -> list[Evidence]:
    rows = list(tr)
    if rows[0].t > EPS:
        rows.insert(0, SemanticUpdate(t=0.0, progress=0.0, subtask=1, completion=0.0,
                                      source=rows[0].source))
    t = [u.t for u in rows]
    p = [u.progress for u in rows]
    n = len(rows) - 1  # intervals k: [t_k, t_{k+1}]
    gain = [p[k + 1] - p[k] for k in range(n)]
    span = [max(t[k + 1] - t[k], EPS) for k in range(n)]

    def still(k: int, beyond: int) -> float:
        """Still time of interval ``k`` whose gain was made at the rate of ``beyond``."""
        if not (0 <= k < n and 0 <= beyond < n) or gain[k] <= 0:
            return 0.0
        rate = gain[beyond] / span[beyond]
        return max(0.0, span[k] - gain[k] / rate) if rate > gain[k] / span[k] else 0.0

    out, k = [], 0
    while k < n:
        if abs(gain[k]) >= r.flat_points or _finished(rows[k], plan_len, r):
            k += 1
            continue
        b = k
        while b + 1 < n and abs(gain[b + 1]) < r.flat_points and \
                not _finished(rows[b + 1], plan_len, r):
            b += 1
        start = t[k] - still(k - 1, k - 2)
        end = t[b + 1] + still(b + 1, b + 2)
        if motion is not None:
            start, end = max(start, motion.active_start), min(end, motion.active_end)
            kinematic = all(u.source == "kinematic" for u in rows[k:b + 2])
            if kinematic and motion.still_share(start, end) < r.stall_still_share:
                k = b + 1
                continue
        if end - start >= r.stall_seconds - EPS:
            out.append(_item("stall", rows, start, end, end - start, r.stall_seconds,
                             rows[k].subtask, f"no progress for {end - start:.1f} s at "
                             f"progress {p[k]:.0f}", dur))
        k = b + 1
    return out


def _incomplete(tr: Sequence[SemanticUpdate], plan_len: int, r: AnomalyRules,
                dur: float) -> list[Evidence]:
    last = tr[-1]
    if _finished(last, plan_len, r):
        return []
    start = tr[-2].t if len(tr) > 1 else 0.0
    for k in range(len(tr) - 1, 0, -1):
        if tr[k].progress - tr[k - 1].progress >= r.flat_points:
            start = min(tr[k].t, start)
            break
    else:
        start = 0.0
    reached = max(u.subtask for u in tr)
    why = (f"the episode ended during step {last.subtask} of {max(plan_len, reached)} "
           f"with progress {last.progress:.0f}")
    if plan_len > 0 and reached < plan_len:
        why += f"; the last step ({plan_len}) was never reached"
    return [_item("incomplete", tr, start, max(dur, last.t), last.progress,
                  r.complete_progress, last.subtask, why, max(dur, last.t))]


def _merge(items: list[Evidence], gap: float) -> list[Evidence]:
    """Merge items of one metric whose windows overlap or lie at most ``gap`` s apart
    (value: the larger; a stall's value: the merged span)."""
    out: list[Evidence] = []
    for e in sorted(items, key=lambda e: (e.metric, e.t_start, e.t_end)):
        prev = out[-1] if out else None
        if prev is not None and prev.metric == e.metric and e.t_start <= prev.t_end + gap:
            end = max(prev.t_end, e.t_end)
            value = end - prev.t_start if e.metric == "stall" else \
                max(prev.value or 0.0, e.value or 0.0)
            out[-1] = prev.model_copy(update={
                "t_end": end, "value": round(value, 3), "detail": f"{prev.detail}; {e.detail}",
                "source": "+".join(sorted(set(prev.source.split("+")) |
                                          set(e.source.split("+"))))})
        else:
            out.append(e)
    return out


def _fold_drops(drops: list[Evidence], backs: list[Evidence]) -> tuple[list[Evidence],
                                                                        list[Evidence]]:
    """Fold each drop overlapping a backtracking window into that item."""
    kept = []
    backs = list(backs)
    for d in drops:
        hit = next((i for i, b in enumerate(backs)
                    if d.t_start <= b.t_end + EPS and b.t_start <= d.t_end + EPS), None)
        if hit is None:
            kept.append(d)
            continue
        b = backs[hit]
        backs[hit] = b.model_copy(update={
            "t_start": min(b.t_start, d.t_start), "t_end": max(b.t_end, d.t_end),
            "value": max(b.value or 0.0, d.value or 0.0), "detail": f"{b.detail}; {d.detail}"})
    return kept, backs


def trace_anomalies(trace: list[SemanticUpdate], plan_len: int, duration: float,
                    rules: AnomalyRules | None = None, motion: Motion | None = None
                    ) -> list[Evidence]:
    """Semantic evidence items from a trace (module docstring); [] for an empty trace.

    ``trace`` in time order; ``plan_len`` the plan's length (0: no plan, the subtask
    condition of completion is then dropped); ``duration`` the episode's, in seconds;
    ``motion`` the telemetry's view of the arms (None: the trace alone is judged).
    """
    if not trace:
        return []
    r = rules or AnomalyRules()
    tr = sorted(trace, key=lambda u: u.t)
    duration = max(duration, tr[-1].t)
    steps = sorted(b.t - a.t for a, b in itertools.pairwise(tr))
    gap = steps[len(steps) // 2] + EPS if steps else EPS
    backs = _merge(_backtracking(tr, r, duration), gap)
    drops, backs = _fold_drops(_merge(_drops(tr, r, duration), gap), backs)
    items = _merge(backs, gap) + drops + _merge(_stalls(tr, plan_len, r, duration, motion), gap) + \
        _incomplete(tr, plan_len, r, duration)
    items.sort(key=lambda e: (e.t_start, e.metric, e.t_end))
    return [e.model_copy(update={"id": f"S{k}"}) for k, e in enumerate(items, start=1)]
