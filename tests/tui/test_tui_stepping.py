"""Stepping through episodes: what is drawn at once, what the store corrects, the
footer's keys, the evidence table's keys and mouse, text that keeps its layout."""

from __future__ import annotations

import asyncio
import gc
from pathlib import Path

from rich.console import Console
from rich.text import Text
from textual.app import App, ComposeResult
from textual.widgets._footer import FooterKey
from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.report import Assessment, Evidence
from dqaf_tui.runtime import tui_runtime
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.widgets.evidence_table import MAX_ROWS, EvidenceTable
from dqaf_tui.widgets.key_footer import KeyFooter
from dqaf_tui.widgets.queue_table import QueueTable
from dqaf_tui.widgets.score_header import ScoreHeader
from dqaf_tui.widgets.strips import text_segments
from dqaf_tui.widgets.wrapped_text import WrappedText

SIZE = (120, 40)
KEYS = ("episode_0001", "episode_0002")


def header(screen: EpisodeScreen) -> str:
    return str(screen.query_one("#score").render())


async def open_newest(app, pilot, keys=KEYS, assessment=make_assessment) -> EpisodeScreen:
    """Episodes ``keys`` assessed; the newest (the last) open on the episode screen."""
    await settle(pilot)
    for key in keys:
        app.engine.discover(key, state="complete")
        app.engine.assess(key, assessment(key))
    await settle(pilot)
    await pilot.press("enter")
    await settle(pilot)
    screen = app.screen
    assert isinstance(screen, EpisodeScreen) and screen.key == keys[-1]
    return screen


async def test_next_is_drawn_from_the_queue_before_the_store_answers(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_newest(app, pilot)
        release = asyncio.Event()
        read = app.load_detail

        async def slow_store(key: str):
            await release.wait()
            return await read(key)

        app.load_detail = slow_store
        await pilot.press("n")
        await pilot.pause()
        assert screen.detail is not None and screen.detail.row.key == "episode_0001"
        assert "episode_0001" in header(screen)
        release.set()
        await settle(pilot)


async def test_the_store_corrects_what_the_queue_knew(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_newest(app, pilot)
        # Decided elsewhere (another station): the store has it, the queue model not.
        app.engine.store.record_decision("episode_0001", "accept", "bo", task="pick_can")
        await pilot.press("n")
        await settle(pilot)
        assert screen.detail is not None and screen.detail.row.decision == "accept"
        assert "ACCEPT by bo" in header(screen)


async def test_footer_dims_undo_in_place_and_its_keys_still_work(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_newest(app, pilot)
        await pilot.press("a")
        await settle(pilot)
        footer = screen.query_one(KeyFooter)
        keys = {k.action: k for k in footer.query(FooterKey)}
        assert not keys["undo"].has_class("-disabled")

        await pilot.press("n")  # an undecided episode: nothing to undo
        await settle(pilot)
        assert {k.action: k for k in footer.query(FooterKey)} == keys, "not recomposed"
        assert keys["undo"].has_class("-disabled")

        await pilot.press("p")  # back to the accepted one: undo enabled again ...
        await settle(pilot)
        assert not keys["undo"].has_class("-disabled")
        await pilot.click(keys["undo"], offset=(1, 0))  # ... and a click on it undoes
        await settle(pilot)
        assert app.engine.store.current_decision("episode_0002") is None


async def test_footer_shows_a_remapped_key(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_newest(app, pilot)
        app.set_keymap({"next": "j"})
        await settle(pilot)
        shown = {k.action: k.key_display for k in screen.query_one(KeyFooter).query(FooterKey)}
        assert shown["next"] == "j"


async def test_covered_queue_redraws_when_shown_again(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await open_newest(app, pilot)
        queue = app.screen_stack[-2]
        assert isinstance(queue, QueueScreen)
        table = queue.query_one(QueueTable)
        app.engine.discover("episode_0003", state="complete")
        await pilot.press("a")
        await settle(pilot)
        assert table.row_count == 2, "not rebuilt under the episode screen"
        await pilot.press("escape")
        await settle(pilot)
        assert app.screen is queue and table.row_count == 3
        assert "accept" in str(table.get_cell("episode_0002", "decision"))


def many_evidence(key: str) -> Assessment:
    """The test report with twelve more (near, minor) items, one per half second."""
    a = make_assessment(key)
    extra = [Evidence(id=f"X{i:02d}", kind="telemetry", metric="ldlj", value=7.0,
                      threshold=8.0, status="near", severity="minor", t_start=i * 0.5,
                      t_end=i * 0.5 + 1.0, subtask=1) for i in range(12)]
    return a.model_copy(update={"evidence": a.evidence + extra})


async def test_evidence_table_keys_scroll_and_mouse_select(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_newest(app, pilot, assessment=many_evidence)
        table = screen.query_one(EvidenceTable)
        detail = screen.query_one("#evidence-text", WrappedText)
        assert table.row_count == 15 and table.selected is not None
        assert table.selected.id == "E1", "the worst item first"
        assert str(detail.render()).startswith("E1 ")

        table.focus()
        await pilot.press(*["down"] * 9)
        await settle(pilot)
        assert table.cursor_row == 9 and table.scroll_y > 0, "scrolled to keep it in view"
        chosen = table.selected
        assert chosen is not None and str(detail.render()).startswith(chosen.id)

        await pilot.press("ctrl+home")
        await settle(pilot)
        assert (table.cursor_row, table.scroll_y) == (0, 0)
        await pilot.press("pagedown")
        await settle(pilot)
        assert table.cursor_row >= MAX_ROWS - 1 and table.scroll_y > 0, "a page down"

        await pilot.press("ctrl+home")
        await settle(pilot)
        await pilot.click(table, offset=(3, 4))  # border, header, rows 0 and 1, row 2
        await settle(pilot)
        assert table.cursor_row == 2
        clicked = table.selected
        assert clicked is not None and str(detail.render()).startswith(clicked.id)


class TextApp(App[None]):
    CSS = "WrappedText { width: 20; }"

    def compose(self) -> ComposeResult:
        yield WrappedText("one line")


async def test_wrapped_text_lays_out_only_when_its_height_changes() -> None:
    app = TextApp()
    async with app.run_test(size=(40, 10)) as pilot:
        text = app.query_one(WrappedText)
        await pilot.pause()
        assert text.size.height == 1
        layouts: list[object] = []
        app.screen.screen_layout_refresh_signal.subscribe(text, layouts.append)

        text.update("another line")
        await pilot.pause()
        assert layouts == [] and str(text.render()) == "another line"

        text.update("a text long enough to wrap onto three lines")
        await pilot.pause()
        # at least one layout pass (Textual may publish the refresh more than once)
        assert layouts and text.size.height == 3


async def test_collector_freeze_lasts_as_long_as_the_app(tmp_path: Path) -> None:
    """In run_app's runtime the app freezes the heap once its engine is ready, until
    that runtime ends; then the heap is frozen only if it was before (by whatever ran
    earlier: a freeze made elsewhere is left alone)."""
    frozen_before = gc.get_freeze_count() > 0
    app = make_app(tmp_path, auto_open=False)
    with tui_runtime():
        async with app.run_test(size=SIZE) as pilot:
            await settle(pilot)
            assert gc.get_freeze_count() > 0
        assert gc.get_freeze_count() > 0, "until the runtime ends, not the app"
    assert (gc.get_freeze_count() > 0) == frozen_before


async def test_the_app_alone_leaves_the_collector_alone(tmp_path: Path) -> None:
    frozen_before = gc.get_freeze_count() > 0
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert (gc.get_freeze_count() > 0) == frozen_before
    assert (gc.get_freeze_count() > 0) == frozen_before


def test_text_without_spans_keeps_its_style() -> None:
    console = Console()
    (segment,) = text_segments(Text("exceed", style="bold red"), console)
    assert segment.style == console.get_style("bold red")


async def test_episodes_assessed_in_quick_succession_open_fully_drawn(tmp_path: Path) -> None:
    """The second fresh assessment arrives before the first one's screen is mounted:
    the screen that ends up open shows its episode's assessment, header included."""
    app = make_app(tmp_path)  # opens fresh assessments automatically
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        for key in ("episode_0001", "episode_0002"):
            app.engine.discover(key, state="complete")
        await settle(pilot)
        app.engine.assess("episode_0001", make_assessment("episode_0001", score=3.0))
        app.engine.assess("episode_0002", make_assessment("episode_0002", score=7.0))
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodeScreen) and screen.detail is not None
        assert screen.detail.assessment is not None
        header = str(screen.query_one(ScoreHeader).render())
        assert screen.key in header and "no assessment yet" not in header
        assert f"q {screen.detail.assessment.quality.score:.1f}/10" in header
