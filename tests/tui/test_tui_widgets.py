"""The drawing functions of the widgets, the queue model and the frame reader, without
an app."""

from __future__ import annotations

from tui_fakes import make_assessment

from dqaf_tui.events import Alert, StateChanged
from dqaf_tui.sources.frame_at import frame_at
from dqaf_tui.watch.queue_model import QueueModel, QueueRow
from dqaf_tui.widgets.evidence_detail import aligned_update, frame_time
from dqaf_tui.widgets.evidence_table import ordered
from dqaf_tui.widgets.feedback_panel import feedback_block
from dqaf_tui.widgets.frame_view import frame_image
from dqaf_tui.widgets.metric_rows import metric_line
from dqaf_tui.widgets.progress_trace import braille_curve
from dqaf_tui.widgets.timeline import GUTTER, column_of, runs


def test_braille_curve_is_continuous_and_ends_with_the_trace() -> None:
    cells = braille_curve([(0.0, 0.0), (5.0, 100.0)], duration=10.0, width=10, rows=2)
    lit = {c for row in cells for c, bits in enumerate(row) if bits}
    assert lit == set(range(5)), "drawn from 0 s to 5 s only"
    assert cells[1][0] and cells[0][4], "from the bottom left up to the top"
    for c in range(5):  # no gaps: every column has at least one dot
        assert cells[0][c] or cells[1][c]


def test_metric_line_colours_segments_by_status() -> None:
    a = make_assessment("e1", chatter=3.1)
    line = metric_line(a, "gripper_chatter", width=50)
    assert line.plain.startswith("chatter") and len(line.plain) == GUTTER + 50
    red = [s for s in line.spans if "red" in str(s.style) and s.start >= GUTTER]
    cols = {i - GUTTER for s in red for i in range(s.start, s.end)}
    assert cols and min(cols) >= column_of(5.0, 12.5, 50) and max(cols) < \
        column_of(10.0, 12.5, 50), "only segments 2 and 3 (5-10 s) exceed"


def test_runs_merge_equal_styles() -> None:
    text = runs([("a", "red"), ("b", "red"), ("c", ""), ("d", "red")])
    assert text.plain == "abcd" and len(text.spans) == 2


def test_evidence_order_and_alignment() -> None:
    a = make_assessment("e1")
    assert [e.id for e in ordered(a.evidence)] == ["E1", "E2", "E3"]
    e2 = a.evidence_by_id()["E2"]
    update = aligned_update(a, e2)
    assert update is not None and update.anomaly and update.t == 7.5
    assert frame_time(a, e2) == 7.5


def test_feedback_block_says_what_where_and_change() -> None:
    a = make_assessment("e1")
    text = feedback_block(a.feedback[0], a.plan).plain
    assert "MAJOR" in text and "Grasp the can" in text and "5.0–10.0 s" in text
    assert "[E1]" in text and "Close the hand once" in text


def test_a_feedback_item_on_near_evidence_reads_near_not_minor() -> None:
    """The header counts minor errors over their threshold; an item whose evidence only
    came close says ``near``, so the list and the count agree."""
    from dqaf_tui.report import FeedbackItem, FeedbackWhere

    item = FeedbackItem(what="jerky", where=FeedbackWhere(t_start=5.0, t_end=7.5),
                        change="To keep a margin: move steadily.", evidence=["E2"],
                        severity="minor")
    assert feedback_block(item, []).plain.startswith(" minor ")
    assert feedback_block(item, [], frozenset({"E2"})).plain.startswith(" near ")
    summary = item.model_copy(update={"what": "No problems found", "evidence": []})
    assert feedback_block(summary, []).plain.startswith(" ok "), "a summary is no fault"
    mixed = item.model_copy(update={"evidence": ["E2", "E3"]})
    assert feedback_block(mixed, [], frozenset({"E2"})).plain.startswith(" minor ")
    major = item.model_copy(update={"severity": "major"})
    assert feedback_block(major, [], frozenset({"E2"})).plain.startswith(" MAJOR ")


def test_frame_of_a_missing_episode_is_a_caption_not_an_error(tmp_path) -> None:
    frame = frame_at(tmp_path / "nowhere", 2.0)
    assert frame.image is None and "no camera" in frame.caption
    image, caption = frame_image(tmp_path / "nowhere", 2.0)
    assert image is None and caption == frame.caption


def test_queue_model_filters_sorts_and_applies_events() -> None:
    model = QueueModel()
    for key, score in (("a", 8.0), ("b", 3.0), ("c", None)):
        model.put(QueueRow(key=key, task="pick", state="assessed" if score else "recording",
                           score=score, assessment_id=1 if score else None))
    model.sort = "score"
    assert [r.key for r in model.visible()] == ["b", "a", "c"]
    model.filter_text = "assessed"
    assert [r.key for r in model.visible()] == ["b", "a"]
    assert model.neighbour("b", +1) == "a" and model.neighbour("a", +1) is None
    done = model.apply(StateChanged("c", state="failed", reason="data.json is empty"))
    assert done.notice is not None and model.errors["c"] == "data.json is empty"
    assert model.apply(Alert("c", metric="stall", message="no motion")).live_only
    assert model.alerts["c"][0].message == "no motion"


def test_frame_is_read_from_a_recorded_episode(tmp_path) -> None:
    import numpy as np

    from dqaf_tui.simulate.recorder import RecorderWriter

    writer = RecorderWriter(tmp_path / "episode_0001", fps=10.0)
    writer.create()
    state = {"left_arm": [0.0] * 7, "right_arm": [0.0] * 7, "left_ee": [0.0] * 6,
             "right_ee": [0.0] * 6}
    for i in range(5):
        img = np.full((48, 64, 3), 40 * i, dtype=np.uint8)
        writer.add(state, state, images={"color_0": img})
    writer.finish()
    frame = frame_at(tmp_path / "episode_0001", 0.31)
    assert frame.image is not None and frame.image.shape == (48, 64, 3)
    assert frame.caption == "color_0 at 0.3 s"
    image, caption = frame_image(tmp_path / "episode_0001", 0.31)
    assert image is not None and image.size == (64, 48) and caption == frame.caption


def test_the_telemetry_title_says_where_the_limits_come_from() -> None:
    """Against the robot's defaults a take's limits are no expert's: the title says so
    first, where an 80-column box still shows it."""
    from dqaf_tui.report import ThresholdInfo
    from dqaf_tui.screens.episode import metrics_title

    a = make_assessment("e1")
    titles = {src: metrics_title(a.model_copy(update={"thresholds": ThresholdInfo(
        source=src, n_experts=n)})) for src, n in (("uncalibrated", 0), ("calibrated", 5),
                                                   ("manual", 0))}
    assert titles["uncalibrated"].startswith(
        "Telemetry per segment · default limits: not calibrated"), titles
    assert titles["calibrated"].startswith("Telemetry per segment · 5 experts' limits")
    assert titles["manual"].startswith("Telemetry per segment · the task file's limits")
    assert all(len(t.split(" (left")[0]) <= 76 for t in titles.values())
