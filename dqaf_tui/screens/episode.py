"""The episode screen: one assessment in full, and the keys to decide on it.

Top: score, verdict, error counts, decision (the header shortens itself to keep them
on a narrow terminal). Then the feedback (what / where / what to change), the semantic
progress trace with its subtask bands, the telemetry per segment against thresholds,
the per-step telemetry traces under it (on the same time axis), and the evidence
table whose selected row shows its detail, the operator's camera frame and the
expert's at the matching moment. A take that could not be assessed shows why (the
header and the feedback panel) instead.

Two layouts, chosen by the terminal's width (:data:`WIDE`) and rebuilt when a resize
crosses it, so that what matters is on the first screen without scrolling:

- wide (120x40): left, the feedback (scrolling in the room the charts leave), the
  progress trace, the segment rows and the per-step traces; right, the evidence, its
  detail and both frames;
- narrow (80x24): one scrolling column, ordered feedback (a few lines, scrolling),
  evidence, segment rows, the frames (their captions on the first screen), then the
  evidence's detail, the per-step traces and the progress trace below the fold.

The per-step traces are computed from the recording (``analysis.traces``, read off the
UI thread through ``sources.episode_cache``): the stored report holds no per-step
series.

Thin: the detail comes from the station, drawn at once from its queue model and then
as the store has it (read off the UI thread); decisions are forwarded to it. Accept and
redo are enabled while an assessment is on screen, and on a failed take (redo marks
it; the station refuses an accept with a message).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar, cast

from textual import events, on, work
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.screen import Screen
from textual.timer import Timer
from textual.worker import get_current_worker

from dqaf_tui import keymap as k

if TYPE_CHECKING:
    from dqaf_tui.analysis.traces import StepTrace
from dqaf_tui.episode import EpisodeState
from dqaf_tui.report import Assessment, Evidence
from dqaf_tui.screens.messages import RowsChanged
from dqaf_tui.screens.station import EpisodeDetail, Station
from dqaf_tui.watch.provisional import PREFIX as PROVISIONAL
from dqaf_tui.widgets.evidence_detail import EvidenceDetail
from dqaf_tui.widgets.evidence_table import EvidenceTable
from dqaf_tui.widgets.feedback_panel import FeedbackPanel
from dqaf_tui.widgets.frame_view import SETTLE_S
from dqaf_tui.widgets.key_footer import KeyFooter
from dqaf_tui.widgets.metric_rows import MetricRows
from dqaf_tui.widgets.progress_trace import ProgressTrace
from dqaf_tui.widgets.score_header import ScoreHeader
from dqaf_tui.widgets.status_bar import StatusBar
from dqaf_tui.widgets.telemetry_traces import TelemetryTraces, Window

WIDE = 110
"""From this many columns the episode screen uses its two-column layout."""
NARROW_EVIDENCE_ROWS = 3
"""Evidence rows the narrow layout shows before the table scrolls."""


def evidence_windows(a: Assessment) -> list[Window]:
    """The time windows of ``a``'s telemetry evidence, to shade on the per-step traces."""
    return [(e.metric, e.t_start, e.t_end, e.status) for e in a.evidence
            if e.kind == "telemetry"]


def load_traces(a: Assessment) -> list[StepTrace] | str:
    """The per-step traces of ``a``'s recording, or why there are none (off the UI
    thread: it reads the recording)."""
    from dqaf_tui.analysis.traces import step_traces
    from dqaf_tui.sources.episode_cache import load_episode

    ep = a.episode
    try:
        episode = load_episode(ep.path, ep.id, ep.format, ep.robot or None)
    except Exception as exc:  # an unreadable or vanished recording: say so in the chart
        return f"per-step telemetry unavailable ({exc})"
    traces = step_traces(episode)
    return list(traces) if traces else "too few samples for per-step telemetry"


def provisional_note(a: Assessment | None) -> str | None:
    """The note that makes ``a`` a provisional assessment (``watch.provisional``), None
    for a final one."""
    if a is None:
        return None
    return next((n for n in a.provenance.notes if n.startswith(PROVISIONAL)), None)


def trace_title(a: Assessment) -> str:
    source = a.provenance.semantic_backend
    done = {True: "plan completed", False: "plan not completed", None: ""}[a.plan_completed]
    return " · ".join(p for p in ("Semantic progress", source, done) if p)


METRICS_TITLE = "Telemetry per segment (left: whole take, value / threshold)"


def metrics_title(a: Assessment | None) -> str:
    """The telemetry rows' title, with where the thresholds come from first (a take
    judged against the robot's defaults says so: its limits are no expert's), then how
    to read the rows."""
    th = a.thresholds if a is not None else None
    if th is None:
        return METRICS_TITLE
    source = {"calibrated": f"{th.n_experts} experts' limits" if th.n_experts
              else "calibrated limits",
              "uncalibrated": "default limits: not calibrated",
              "manual": "the task file's limits"}[th.source]
    return f"Telemetry per segment · {source} (left: whole take, value / threshold)"


class EpisodeScreen(Screen[None]):
    """One episode's assessment (see module docstring)."""

    TITLE = "Episode"
    BINDINGS: ClassVar = [
        k.binding(k.ACCEPT, "accept", "Accept"),
        k.binding(k.REDO, "redo", "Redo"),
        k.binding(k.UNDO, "undo", "Undo"),
        k.binding(k.NEXT, "next", "Next"),
        k.binding(k.PREVIOUS, "previous", "Prev"),
        k.binding(k.BACK, "back", "Back"),
    ]

    def __init__(self, key: str) -> None:
        super().__init__()
        self.key = key
        self.detail: EpisodeDetail | None = None
        self._binding_state: tuple[bool, bool] = (False, False)
        self.wide = self.app.size.width >= WIDE
        self._steps_timer: Timer | None = None

    @property
    def station(self) -> Station:
        return cast(Station, self.app)

    @property
    def assessment(self) -> Assessment | None:
        return None if self.detail is None else self.detail.assessment

    def compose(self) -> ComposeResult:
        yield ScoreHeader(id="score")
        if self.wide:
            with Horizontal(id="episode-body", classes="-wide"):
                with Vertical(id="episode-main"):
                    with VerticalScroll(id="feedback-box", classes="section"):
                        yield FeedbackPanel(id="feedback")
                    yield ProgressTrace(id="trace", classes="section")
                    yield MetricRows(id="metrics", classes="section")
                    yield TelemetryTraces(id="steps", classes="section")
                with VerticalScroll(id="episode-side"):
                    yield EvidenceTable(id="evidence", classes="section")
                    yield EvidenceDetail(id="evidence-detail")
        else:
            with VerticalScroll(id="episode-body", classes="-narrow"):
                with VerticalScroll(id="feedback-box", classes="section"):
                    yield FeedbackPanel(id="feedback")
                yield EvidenceTable(id="evidence", classes="section",
                                    max_rows=NARROW_EVIDENCE_ROWS)
                yield MetricRows(id="metrics", classes="section")
                yield EvidenceDetail(id="evidence-detail", frames_first=True)
                yield TelemetryTraces(id="steps", classes="section")
                yield ProgressTrace(id="trace", classes="section")
        yield StatusBar()
        yield KeyFooter()

    def on_mount(self) -> None:
        self._titles()
        self.query_one(ScoreHeader).show(self.key, None, "loading")
        self.detail = None  # anything shown before the screen was mounted is drawn again
        self.show_key(self.key)

    def _titles(self) -> None:
        self.query_one("#feedback-box").border_title = "Feedback"
        self.query_one("#metrics").border_title = METRICS_TITLE
        self.query_one("#steps").border_title = "Telemetry per step"
        self.query_one("#evidence").border_title = "Evidence"

    async def on_resize(self, event: events.Resize) -> None:
        """A resize across :data:`WIDE` rebuilds the screen in the other layout and
        draws the episode again."""
        wide = event.size.width >= WIDE
        if wide == self.wide:
            return
        self.wide = wide
        await self.recompose()
        self.refresh_bindings()  # the new footer shows its keys at the next bindings signal
        self._titles()
        detail, self.detail = self.detail, None
        if detail is not None:
            self.show(detail)

    # ---- loading and drawing ----------------------------------------------------

    def show_key(self, key: str) -> None:
        """Switch to episode ``key``: drawn at once from the app's queue model when it
        has the row, then from the store as read in the background (after that first
        frame is on screen, so the read does not compete with drawing it)."""
        self.key = key
        detail = self.station.detail_now(key)
        if detail is None:
            self.load(key)
        else:
            self.show(detail)
            self.call_after_refresh(self.load, key)

    @work(exclusive=True, group="detail", exit_on_error=False)
    async def load(self, key: str) -> None:
        """Show ``key`` as the store has it, unless the operator moved on meanwhile."""
        detail = await self.station.load_detail(key)
        if detail is not None and key == self.key:
            self.show(detail)

    def show(self, detail: EpisodeDetail) -> None:
        """Draw ``detail``: a new assessment redraws everything, the same one with a
        changed row only the header (a decision changed), an unchanged one nothing."""
        old = self.detail
        if (old is not None and old.row == detail.row and old.problem == detail.problem
                and old.assessment is detail.assessment):
            return
        same = (old is not None and old.assessment is not None
                and old.assessment is detail.assessment)
        self.detail = detail
        self.key = detail.row.key
        row, a = detail.row, detail.assessment
        failure = self._failure(detail)
        pending = provisional_note(a)
        self.query_one(ScoreHeader).show(row.key, a, detail.problem or row.state,
                                         row.decision, row.decided_by, failure, row.path,
                                         pending is not None)
        bindings = (a is not None or failure is not None, bool(row.decision))
        if bindings != self._binding_state:
            self._binding_state = bindings
            self.refresh_bindings()
        if same:
            return
        self.query_one(FeedbackPanel).show(a, failure, pending)
        trace = self.query_one(ProgressTrace)
        if a is None:
            trace.show([], 0.0, empty="no assessment yet")
        else:
            trace.border_title = trace_title(a)
            trace.show([(u.t, u.progress) for u in a.semantic_trace], a.episode.duration_s,
                       a.plan, [u.t for u in a.semantic_trace if u.anomaly])
        rows = self.query_one(MetricRows)
        rows.border_title = metrics_title(a)
        rows.show(a)
        steps = self.query_one(TelemetryTraces)
        if a is None:
            steps.show_message("no assessment yet")
        else:
            steps.show_message("reading the per-step telemetry…")
            if self._steps_timer is not None:
                self._steps_timer.stop()
            # after the frames' wait: a take passed over with n is never read
            self._steps_timer = self.set_timer(SETTLE_S, lambda: self._load_steps(a))
        table = self.query_one(EvidenceTable)
        table.show(a)
        self._show_evidence(table.selected)
        for scroll in self.query(VerticalScroll):
            scroll.scroll_home(animate=False)
        if a is not None and row.assessment_id is not None:
            assessment_id = row.assessment_id
            self.call_after_refresh(self.station.feedback_displayed, row.key, assessment_id)

    @work(thread=True, exclusive=True, group="steps", exit_on_error=False)
    def _load_steps(self, a: Assessment) -> None:
        traces = load_traces(a)
        if not get_current_worker().is_cancelled:
            self.app.call_from_thread(self._steps_loaded, a, traces)

    def _steps_loaded(self, a: Assessment, traces: list[StepTrace] | str) -> None:
        if self.assessment is not a or not self.is_attached:
            return  # the operator moved on meanwhile
        steps = self.query_one(TelemetryTraces)
        if isinstance(traces, str):
            steps.show_message(traces)
        else:
            steps.show(traces, a.episode.duration_s, evidence_windows(a))

    def _failure(self, detail: EpisodeDetail) -> str | None:
        """Why the take on screen could not be assessed (None unless it failed): the
        store's reason, else the error this session saw."""
        row = detail.row
        if detail.assessment is not None or row.state != EpisodeState.FAILED:
            return None
        return row.reason or self.station.model.errors.get(row.key) or "analysis failed"

    def on_rows_changed(self, message: RowsChanged) -> None:
        if self.key in message.keys:
            self.show_key(self.key)

    @on(EvidenceTable.Selected)
    def _evidence(self, event: EvidenceTable.Selected) -> None:
        self._show_evidence(event.evidence)

    def _show_evidence(self, e: Evidence | None) -> None:
        """The detail of the selected evidence, and its time window on the trace."""
        self.query_one(EvidenceDetail).show(self.assessment, e)
        window = None if e is None else (e.t_start, e.t_end)
        self.query_one(ProgressTrace).set_highlight(window)
        self.query_one(TelemetryTraces).set_highlight(window)

    # ---- actions ------------------------------------------------------------------

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action in ("accept", "redo"):
            return True if self.detail is not None and (
                self.assessment is not None or self._failure(self.detail)) else None
        if action == "undo":
            return True if self.detail is not None and self.detail.row.decision else None
        return True

    def action_accept(self) -> None:
        self.station.decide(self.key, "accept")

    def action_redo(self) -> None:
        self.station.decide(self.key, "redo")

    def action_undo(self) -> None:
        self.station.decide(self.key, "undo")

    def action_next(self) -> None:
        self._step(+1)

    def action_previous(self) -> None:
        self._step(-1)

    def _step(self, step: int) -> None:
        key = self.station.model.neighbour(self.key, step)
        if key is None:
            self.notify("no " + ("next" if step > 0 else "previous") + " episode",
                        timeout=2)
            return
        self.show_key(key)

    def action_back(self) -> None:
        self.dismiss()
