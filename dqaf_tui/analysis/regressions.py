"""Backtracking from two signals: the progress trace and the arm trajectory itself.

- **Trace regressions** (``anomalies``: ``backtracking``, ``progress_drop``): progress
  going back, read from the semantic trace.
- **Retraces** (``retrace.find_retraces``): the arms go back along their own recent
  poses and then do that motion again, found in the trajectory without any reference.

They are fused into one list of evidence items (kind ``semantic``):

- a retrace overlapping trace regressions is one item with them: the union of their
  windows, the trace item's value (progress points lost), source ``<trace
  source>+trajectory``, major;
- a retrace alone is its own ``backtracking`` item, source ``trajectory``, major, its
  value the seconds of motion redone;
- a regression read from a **kinematic** trace alone, which no retrace confirms, is a
  minor error: the kinematic estimate reads a regression wherever an operator's path
  or pace departs from the references' (on real takes of other sessions: 2 of 28 clean
  takes), while an operator who really goes back redoes their own motion, which the
  trajectory shows. A regression seen by a VLM stays major.
"""

from __future__ import annotations

from collections.abc import Sequence

from dqaf_tui.analysis.retrace import Retrace
from dqaf_tui.report import Evidence

REGRESSIONS = ("backtracking", "progress_drop")
EPS = 1e-6


def retrace_item(r: Retrace) -> Evidence:
    """The evidence item of one retrace (placeholder id, numbered by the pipeline)."""
    return Evidence(id="", kind="semantic", metric="backtracking", value=round(r.back_s, 3),
                    threshold=None, status="exceed", severity="major",
                    t_start=round(r.t_start, 3), t_end=round(r.t_end, 3),
                    source="trajectory", detail=r.detail)


def _overlaps(a: Evidence, b: Evidence) -> bool:
    return a.t_start <= b.t_end + EPS and b.t_start <= a.t_end + EPS


def fuse(items: Sequence[Evidence], retraces: Sequence[Retrace]) -> list[Evidence]:
    """``items`` (trace evidence) with the retraces fused in (module docstring)."""
    found = [retrace_item(r) for r in retraces]
    used: set[int] = set()
    out = []
    for e in items:
        if e.metric not in REGRESSIONS:
            out.append(e)
            continue
        hits = [k for k, r in enumerate(found) if _overlaps(e, r)]
        if hits:
            used.update(hits)
            rs = [found[k] for k in hits]
            out.append(e.model_copy(update={
                "t_start": min(e.t_start, *(r.t_start for r in rs)),
                "t_end": max(e.t_end, *(r.t_end for r in rs)),
                "severity": "major", "source": f"{e.source}+trajectory",
                "detail": "; ".join([e.detail, *(r.detail for r in rs)])}))
        elif set(e.source.split("+")) == {"kinematic"}:
            out.append(e.model_copy(update={
                "severity": "minor",
                "detail": f"{e.detail}; not confirmed by the arm trajectory (no retrace): "
                          "the progress estimate may have lost the references"}))
        else:
            out.append(e)
    out += [r for k, r in enumerate(found) if k not in used]
    return sorted(out, key=lambda e: (e.t_start, e.metric, e.t_end))
