"""Cross-modal evidence: telemetry runs and semantic anomalies, aligned and numbered.

- Each run of non-ok segments of a metric (``segments.runs``) becomes one telemetry
  evidence item spanning its segments' time window.
- Every item is aligned to the semantic update nearest to its window's midpoint,
  ``argmin_i |t_i - mid|`` (``method.md``), and carries that update's subtask; a run
  over several segments, to the midpoint of its worst segment (:func:`align`).
- The idle ends (``idle_lead_in``, ``idle_lead_out``) are items of status ``info``:
  their duration in seconds, reported for curation and coaching, never an error. One
  shorter than ``MIN_IDLE_S`` is not worth a line and gives no item.
- Ids are stable: items are sorted by (start time, kind, metric) and numbered
  ``E1, E2, ...``; the same assessment inputs always give the same ids.
- A saturation item's detail names the joints that were at a limit in its window, in
  words, with their seconds there, most first: ``...; at a limit: right wrist yaw
  (2.4 s), right wrist pitch (2.3 s)`` (:func:`with_joints`; :func:`joints_of` reads it
  back), so that the feedback can say which joint and what to do with it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np

from dqaf_tui.analysis.segments import Run, Window
from dqaf_tui.report import Evidence, Segment, SemanticUpdate, Trim
from dqaf_tui.robots import spoken_joint

#: Idle ends shorter than this (s) give no evidence item.
MIN_IDLE_S = 0.5
#: Of an idle end, this much (s) next to the motion is kept when trimming.
TRIM_MARGIN_S = 0.3


def from_runs(runs: Sequence[Run], windows: Sequence[Window], theta: dict[str, float],
              source: str = "telemetry") -> list[Evidence]:
    """One evidence item per run; ``value`` is the run's worst segment value."""
    out = []
    for r in runs:
        first, last = windows[r.segments[0]], windows[r.segments[-1]]
        out.append(Evidence(
            id="", kind="telemetry", metric=r.metric, value=round(r.peak, 6),
            threshold=round(theta[r.metric], 6), status=r.status,
            severity=r.severity, t_start=round(first.t_start, 3),
            t_end=round(last.t_end, 3), source=source, detail=r.reason,
            segments=list(r.segments)))
    return out


AT_LIMIT = "; at a limit: "


def with_joints(item: Evidence, joints: Sequence[tuple[str, float]]) -> Evidence:
    """``item`` with the joints at a limit (name, seconds) named in its detail (module
    docstring); unchanged without any."""
    if not joints:
        return item
    named = ", ".join(f"{spoken_joint(name)} ({seconds_text(sec)})" for name, sec in joints)
    return item.model_copy(update={"detail": f"{item.detail}{AT_LIMIT}{named}"})


def seconds_text(sec: float) -> str:
    """A joint's time at its limit: ``2.3 s``, or ``<0.1 s`` for a touch."""
    return f"{sec:.1f} s" if sec >= 0.05 else "<0.1 s"


def joints_of(detail: str) -> list[tuple[str, float]]:
    """The joints (in words, seconds) :func:`with_joints` named in ``detail``; [] when
    it names none."""
    _, found, named = detail.partition(AT_LIMIT)
    if not found:
        return []
    return [(m.group(1).strip(), 0.0 if m.group(2).startswith("<") else float(m.group(2)))
            for m in _JOINT.finditer(named)]


_JOINT = re.compile(r"([^,()]+?) \((<?\d+(?:\.\d+)?) s\)")


def trim_of(lead_in_s: float, lead_out_s: float) -> Trim:
    """The idle ends and the trim they suggest (``Trim``)."""
    return Trim(lead_in_s=round(lead_in_s, 3), lead_out_s=round(lead_out_s, 3),
                cut_start_s=round(max(0.0, lead_in_s - TRIM_MARGIN_S), 3),
                cut_end_s=round(max(0.0, lead_out_s - TRIM_MARGIN_S), 3))


def idle_ends(trim: Trim, duration: float) -> list[Evidence]:
    """The ``info`` items of the idle lead-in and lead-out (module docstring)."""
    out = []
    if trim.lead_in_s >= MIN_IDLE_S:
        out.append(Evidence(
            id="", kind="telemetry", metric="idle_lead_in", value=trim.lead_in_s,
            status="info", severity="minor", t_start=0.0, t_end=trim.lead_in_s,
            source="telemetry", detail=f"the arms held still for {trim.lead_in_s:.1f} s "
            f"before the first deliberate motion (trim {trim.cut_start_s:.1f} s)"))
    if trim.lead_out_s >= MIN_IDLE_S:
        start = round(max(0.0, duration - trim.lead_out_s), 3)
        out.append(Evidence(
            id="", kind="telemetry", metric="idle_lead_out", value=trim.lead_out_s,
            status="info", severity="minor", t_start=start, t_end=round(duration, 3),
            source="telemetry", detail=f"the arms held still for {trim.lead_out_s:.1f} s "
            f"after the last deliberate motion (trim {trim.cut_end_s:.1f} s)"))
    return out


def align(items: Sequence[Evidence], trace: Sequence[SemanticUpdate],
          segments: Sequence[Segment] = ()) -> list[Evidence]:
    """Copy of ``items`` with ``subtask`` from the update nearest each item's time
    (items that already name a subtask keep it). The time is the window's midpoint; for
    a telemetry run over several ``segments``, the midpoint of its worst one (the
    largest value of its metric: every metric is worse higher), so that a 5 s run
    whose violation lies in its first half is named after the step it happened in."""
    if not trace:
        return list(items)
    ts = np.asarray([u.t for u in trace], dtype=np.float64)
    out = []
    for e in items:
        if e.subtask is not None:
            out.append(e)
            continue
        i = int(np.argmin(np.abs(ts - _when(e, segments))))
        out.append(e.model_copy(update={"subtask": trace[i].subtask}))
    return out


def _when(e: Evidence, segments: Sequence[Segment]) -> float:
    """The time an item is aligned at (:func:`align`)."""
    worst: tuple[float, float] | None = None
    for k in e.segments if len(e.segments) > 1 else ():
        value = segments[k].metrics.get(e.metric) if 0 <= k < len(segments) else None
        if value is not None and math.isfinite(value) and (worst is None or value > worst[0]):
            worst = (value, 0.5 * (segments[k].t_start + segments[k].t_end))
    return worst[1] if worst is not None else 0.5 * (e.t_start + e.t_end)


def number(items: Sequence[Evidence]) -> list[Evidence]:
    """Sort by (t_start, kind, metric) and assign ids ``E1..En``."""
    ordered = sorted(items, key=lambda e: (e.t_start, e.kind, e.metric, e.t_end))
    return [e.model_copy(update={"id": f"E{k}"}) for k, e in enumerate(ordered, start=1)]
