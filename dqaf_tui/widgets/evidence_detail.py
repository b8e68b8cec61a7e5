"""The detail of one evidence item: what was measured, the aligned semantic update
(its rationale), and two camera frames side by side: the operator's at that moment and
the expert's at the moment of the reference the alignment matched it to
(:mod:`dqaf_tui.analysis.reference_moment`)."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical

from dqaf_tui.analysis.reference_moment import ReferenceMoment, reference_moment
from dqaf_tui.report import Assessment, Evidence, SemanticUpdate
from dqaf_tui.sources.frame_at import FrameRequest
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


def operator_request(a: Assessment, t: float) -> FrameRequest | str:
    """The operator's frame at ``t`` (any format the report's episode is in)."""
    ep = a.episode
    if not ep.path:
        return "no camera frame (no episode path)"
    return FrameRequest(ep.path, t, ep.id, ep.format, ep.robot or None)


def expert_request(a: Assessment, e: Evidence) -> FrameRequest | str:
    """The expert's frame at the reference moment matching ``e`` (read in a worker: it
    loads the task file), or why there is none."""
    moment = reference_moment(a, aligned_update(a, e))
    if not isinstance(moment, ReferenceMoment):
        return moment
    return FrameRequest(str(moment.episode), moment.t, robot=a.episode.robot or None,
                        reference=True, note=moment.how)


class EvidenceDetail(Vertical):
    """Detail text and the operator's and the expert's frames of the selected evidence."""

    DEFAULT_CSS = """
    EvidenceDetail { height: auto; }
    EvidenceDetail > #evidence-text { height: auto; }
    EvidenceDetail > #frames { height: auto; }
    EvidenceDetail #operator-frame { margin-right: 1; }
    """

    def __init__(self, *, id: str | None = None, frames_first: bool = False) -> None:
        super().__init__(id=id)
        self.frames_first = frames_first
        """The frames above the text (a narrow screen: the table row above already
        says what the item is)."""

    def compose(self) -> ComposeResult:
        if not self.frames_first:
            yield WrappedText(id="evidence-text")  # wraps: rationales can be long
        with Horizontal(id="frames"):
            yield FrameView("operator", id="operator-frame")
            yield FrameView("expert", id="expert-frame")
        if self.frames_first:
            yield WrappedText(id="evidence-text")

    def show(self, a: Assessment | None, e: Evidence | None) -> None:
        body = self.query_one("#evidence-text", WrappedText)
        mine = self.query_one("#operator-frame", FrameView)
        expert = self.query_one("#expert-frame", FrameView)
        if a is None or e is None:
            body.update(Text("no evidence: every segment within thresholds", style="dim")
                        if a is not None else "")
            mine.clear()
            expert.clear()
            return
        body.update(detail_text(a, e))
        t = frame_time(a, e)
        mine.show_request(lambda: operator_request(a, t), t)
        expert.show_request(lambda: expert_request(a, e), t)
