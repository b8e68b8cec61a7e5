"""Cross-check of the VLM trace against the kinematic trace: report both, never choose.

``fuse(vlm_trace, kinematic_trace)`` returns the trace to report and notes:

- with only one trace, that trace unchanged and no cross-check note;
- with both, the VLM trace, where every update that belongs to a run of
  ``min_run`` (2) or more consecutive updates whose progress differs from the kinematic
  progress at the same time by more than ``max_gap`` (30) points is marked
  ``confidence="low"``, and one note per run says where and by how much. The caller
  stores the kinematic trace next to it (``Assessment.kinematic_trace``), so a reader
  sees both; a single disagreeing update is not marked (one noisy answer).

Updates are paired by time (within ``tol`` seconds); unpaired updates are not compared,
and neither are the VLM trace's updates that fell back to kinematic progress (``source``
not ``vlm``): they agree with the kinematic trace by construction, so a trace whose
every update fell back gets no "agree" note.
"""

from __future__ import annotations

from collections.abc import Sequence

from dqaf_tui.report import SemanticUpdate


def _pairs(vlm: Sequence[SemanticUpdate], kin: Sequence[SemanticUpdate], tol: float
           ) -> list[tuple[int, float]]:
    """``(index into vlm, |progress gap|)`` for every VLM update with a kinematic twin."""
    out = []
    j = 0
    for i, u in enumerate(vlm):
        if u.source != "vlm":  # a fallback update: the kinematic one itself
            continue
        while j < len(kin) and kin[j].t < u.t - tol:
            j += 1
        if j < len(kin) and abs(kin[j].t - u.t) <= tol:
            out.append((i, abs(u.progress - kin[j].progress)))
    return out


def fuse(vlm_trace: Sequence[SemanticUpdate] | None,
         kinematic_trace: Sequence[SemanticUpdate] | None, *, max_gap: float = 30.0,
         min_run: int = 2, tol: float = 0.05) -> tuple[list[SemanticUpdate], list[str]]:
    """The trace to report and the cross-check notes (see the module docstring)."""
    vlm = list(vlm_trace or [])
    kin = sorted(kinematic_trace or [], key=lambda u: u.t)
    if not vlm or not kin:
        return (vlm or list(kin)), []
    pairs = _pairs(vlm, kin, tol)
    low: set[int] = set()
    notes: list[str] = []
    run: list[tuple[int, float]] = []

    def close_run() -> None:
        if len(run) >= min_run:
            low.update(i for i, _ in run)
            t0, t1 = vlm[run[0][0]].t, vlm[run[-1][0]].t
            notes.append(f"VLM and kinematic progress disagree by more than {max_gap:g} "
                         f"points at t = {t0:g}..{t1:g} s ({len(run)} updates, up to "
                         f"{max(g for _, g in run):.0f} points): those VLM updates are "
                         "marked low confidence; both traces are in the report")
        run.clear()

    for i, gap in pairs:
        if gap > max_gap:
            if run and i != run[-1][0] + 1:  # not adjacent to the run: a new run
                close_run()
            run.append((i, gap))
        else:
            close_run()
    close_run()
    fused = [u.model_copy(update={"confidence": "low"}) if i in low else u
             for i, u in enumerate(vlm)]
    if not notes and pairs:
        notes.append(f"VLM and kinematic progress agree within {max_gap:g} points "
                     f"(compared at {len(pairs)} updates)")
    return fused, notes
