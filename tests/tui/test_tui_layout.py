"""What is on the first screen, without scrolling, at 120x40 and 80x24.

At 120x40 the episode screen holds every part: the feedback, the progress trace, all
four segment rows, the per-step traces, the evidence, and both camera frames (the
operator's and the expert's, at the matched reference moment). At 80x24 it holds the
header's decision, the feedback's first lines, the evidence, the segment rows and the
frames' captions, and every footer key whole; the queue keeps its decision column and
shows its sort order. The episode is a real sample take assessed by the real pipeline,
so the per-step traces and the frames are read from its recording.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sample_assessments import sample_assessment
from textual.widgets._footer import FooterKey
from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.widgets.frame_view import FrameView
from dqaf_tui.widgets.key_footer import KeyFooter
from dqaf_tui.widgets.queue_table import QueueTable
from dqaf_tui.widgets.telemetry_traces import TelemetryTraces


def on_first_screen(app: Any, selector: str) -> bool:
    """The widget lies whole between the header and the status bar (not scrolled away,
    not cut by the bottom)."""
    region = app.screen.query_one(selector).region
    height = app.size[1]
    return region.height > 0 and region.y >= 1 and region.bottom <= height - 2


def header(app: Any) -> str:
    return str(app.screen.query_one("#score").render())


async def open_sample(app: Any, pilot: Any) -> None:
    await settle(pilot)
    key = "pick_can/episode_0001"  # a key as long as the watcher's (task folder first)
    app.engine.discover(key, state="complete")
    app.engine.assess(key, sample_assessment("episode_0001"))
    await settle(pilot)
    await pilot.press("enter")
    await settle(pilot)
    assert isinstance(app.screen, EpisodeScreen)

    def drawn() -> bool:
        frames = app.screen.query(FrameView)
        return (bool(app.screen.query_one(TelemetryTraces).traces)
                and all(" at " in f.caption and "loading" not in f.caption for f in frames))

    for _ in range(300):  # the traces and frames are read in thread workers
        if drawn():
            break
        await pilot.pause(0.1)
    assert drawn(), [f.caption for f in app.screen.query(FrameView)]
    await settle(pilot)


async def test_everything_is_on_the_first_screen_at_120x40(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=(120, 40)) as pilot:
        await open_sample(app, pilot)
        for part in ("#feedback-box", "#trace", "#metrics", "#steps", "#evidence",
                     "#operator-frame", "#expert-frame"):
            assert on_first_screen(app, part), part
        steps = app.screen.query_one(TelemetryTraces)
        assert [t.name for t in steps.traces] == ["arm speed", "right hand closure",
                                                  "joint-limit margin", "jerk"]
        assert steps.region.height == 4 * 2 + 1 + 1  # two rows each, the axis, the title
        mine = app.screen.query_one("#operator-frame", FrameView)
        expert = app.screen.query_one("#expert-frame", FrameView)
        assert mine.caption.startswith("color_0 at ")
        assert expert.caption.startswith("color_0 at ") and "(matched)" in expert.caption
        assert mine.has_class("-has-frame") and expert.has_class("-has-frame")
        assert "undecided" in header(app) and header(app).rstrip().endswith("s")


async def test_decision_evidence_and_segment_rows_fit_80x24(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await open_sample(app, pilot)
        assert "undecided" in header(app)
        for part in ("#feedback-box", "#evidence", "#metrics"):
            assert on_first_screen(app, part), part
        caption = app.screen.query_one("#operator-frame", FrameView).region
        assert caption.y < 24 - 2, "the frames start on the first screen"
        await pilot.press("a")
        await settle(pilot)
        assert "ACCEPT by ana" in header(app), header(app)
        assert len(header(app)) <= 80, "the header is cut by the terminal"
        keys = list(app.screen.query("FooterKey"))
        palette = next(k for k in keys if k.has_class("-command-palette"))
        others = [k for k in keys if k is not palette]
        assert others and all(k.region.right <= palette.region.x for k in others)
        assert {k.description for k in others} >= {"Accept", "Redo", "Help", "Quit"}


async def test_queue_keeps_its_decision_column_and_shows_its_sort_at_80x24(
        tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=(80, 24)) as pilot:
        await settle(pilot)
        for i in (1, 2):
            key = f"pick_can/experts/episode_000{i}"
            app.engine.discover(key, state="complete")
            app.engine.assess(key, make_assessment(key, score=8.0))
        await settle(pilot)
        await pilot.press("a")
        await settle(pilot)
        table = app.screen.query_one(QueueTable)
        widths = [c.get_render_width(table) for c in table.columns.values()]
        labels = [str(c.label) for c in table.columns.values()]
        assert labels[-1] == "decision" and sum(widths) <= table.size.width
        assert any("accept" in str(table.get_cell_at((r, len(labels) - 1)))
                   for r in range(table.row_count))
        assert "sorted by newest first" in table.border_title
        await pilot.press("s")
        await settle(pilot)
        assert "sorted by oldest first" in table.border_title
        await pilot.resize_terminal(120, 40)
        await settle(pilot)
        assert [str(c.label) for c in table.columns.values()][1] == "task"
        # the room of a wide terminal goes to the keys: whole, not "…an/experts/..."
        keys = {str(table.get_cell_at((r, 0))) for r in range(table.row_count)}
        assert keys == {"pick_can/experts/episode_0001", "pick_can/experts/episode_0002"}
        widths = [c.get_render_width(table) for c in table.columns.values()]
        assert sum(widths) <= table.size.width


async def test_a_resize_across_the_breakpoint_rebuilds_the_other_layout(
        tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=(120, 40)) as pilot:
        await open_sample(app, pilot)
        screen = app.screen
        assert screen.query_one("#episode-body").has_class("-wide")
        await pilot.resize_terminal(80, 24)
        await settle(pilot)
        assert app.screen is screen and screen.query_one("#episode-body").has_class("-narrow")
        assert on_first_screen(app, "#metrics") and on_first_screen(app, "#evidence")
        assert "undecided" in header(app)
        await pilot.resize_terminal(120, 40)
        for _ in range(100):
            await pilot.pause(0.1)
            if screen.query_one(TelemetryTraces).traces:
                break
        assert screen.query_one("#episode-body").has_class("-wide")
        assert len(screen.query_one(TelemetryTraces).traces) == 4
        assert on_first_screen(app, "#steps")
        await settle(pilot)
        keys = [k.key for k in screen.query_one(KeyFooter).query(FooterKey)]
        assert {"a", "r", "escape"} <= set(keys), f"the rebuilt footer shows {keys}"
