"""The detail of one evidence item: what was measured, the aligned semantic update
(its rationale) and the camera frame at that moment."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical

from dqaf_tui.report import Assessment, Evidence, SemanticUpdate
from dqaf_tui.widgets.frame_view import FrameView
from dqaf_tui.widgets.timeline import STATUS_STYLES
from dqaf_tui.widgets.wrapped_text import WrappedText


def aligned_update(a: Assessment, e: Evidence) -> SemanticUpdate | None:
    """The semantic update that explains ``e``: an anomalous one inside its window,
    else the last one inside it, else the one nearest its middle."""
    trace = a.semantic_trace
    if not trace:
        return None
    inside = [u for u in trace if e.t_start <= u.t <= e.t_end]
    flagged = [u for u in inside if u.anomaly]
    if flagged:
        return flagged[0]
    if inside:
        return inside[-1]
    middle = (e.t_start + e.t_end) / 2
    return min(trace, key=lambda u: abs(u.t - middle))


def detail_text(a: Assessment, e: Evidence) -> Text:
    text = Text()
    text.append(f"{e.id} ", style="bold")
    text.append(f"{e.metric} ", style="bold")
    text.append(f"{e.status} ({e.severity})", style=STATUS_STYLES[e.status])
    text.append(f"  {e.t_start:.1f}–{e.t_end:.1f} s")
    if e.subtask is not None:
        name = a.plan[e.subtask - 1] if 0 < e.subtask <= len(a.plan) else ""
        text.append(f"  subtask {e.subtask} {name}".rstrip())
    if e.value is not None:
        text.append(f"\nvalue {e.value:.3g}")
        if e.threshold is not None:
            text.append(f"  threshold {e.threshold:.3g}")
    if e.detail:
        text.append(f"\n{e.detail}")
    update = aligned_update(a, e)
    if update is not None:
        text.append(f"\n{update.source} @ {update.t:.1f} s: ", style="dim")
        text.append(f"subtask {update.subtask}, {update.completion:.0f} % done", style="cyan")
        if update.anomaly:
            text.append("  anomaly", style="bold red")
        if update.rationale:
            text.append(f"\n“{update.rationale}”", style="italic")
    return text


def frame_time(a: Assessment, e: Evidence) -> float:
    """When to look: the aligned update's time, else the middle of the window."""
    update = aligned_update(a, e)
    return update.t if update is not None else (e.t_start + e.t_end) / 2


class EvidenceDetail(Vertical):
    """Detail text and camera frame of the selected evidence."""

    DEFAULT_CSS = """
    EvidenceDetail { height: auto; }
    EvidenceDetail > #evidence-text { height: auto; }
    """

    def compose(self) -> ComposeResult:
        yield WrappedText(id="evidence-text")  # wraps: rationales can be long
        yield FrameView()

    def show(self, a: Assessment | None, e: Evidence | None) -> None:
        body = self.query_one("#evidence-text", WrappedText)
        frame = self.query_one(FrameView)
        if a is None or e is None:
            body.update(Text("no evidence: every segment within thresholds", style="dim")
                        if a is not None else "")
            frame.clear()
            return
        body.update(detail_text(a, e))
        frame.show_at(a.episode.path, frame_time(a, e))
