"""A provisional assessment (the take just ended; the models' final update and feedback
are pending, ``watch.provisional``) reads "provisional" in the header, above the
feedback and in the queue's state cell, and the final one replaces it in place on the
open episode screen and in the queue."""

from __future__ import annotations

from pathlib import Path

from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.watch.provisional import provisional_note
from dqaf_tui.widgets.feedback_panel import FeedbackPanel
from dqaf_tui.widgets.queue_table import QueueTable


async def test_provisional_then_final_in_place(tmp_path: Path) -> None:
    first = make_assessment("episode_0001", score=6.4)
    first.provenance.notes.append(provisional_note(True, True))
    final = make_assessment("episode_0001", score=7.9)
    app = make_app(tmp_path)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        app.engine.assess("episode_0001", first)
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodeScreen)
        head = str(screen.query_one("#score").render())
        assert "provisional" in head and "q 6.4" in head
        shown = screen.query_one(FeedbackPanel).content
        text = "\n".join(str(p) for p in shown.renderables)
        assert text.startswith(" provisional ") and "model's feedback" in text
        app.engine.assess("episode_0001", final)
        await settle(pilot)
        assert app.screen is screen
        head = str(screen.query_one("#score").render())
        assert "provisional" not in head and "q 7.9" in head
        shown = screen.query_one(FeedbackPanel).content
        assert "provisional" not in "\n".join(str(p) for p in shown.renderables)


async def test_the_queue_marks_a_provisional_assessment(tmp_path: Path) -> None:
    first = make_assessment("episode_0001", score=6.4)
    first.provenance.notes.append(provisional_note(False, True))
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        app.engine.assess("episode_0001", first)
        await settle(pilot)
        table = app.screen.query_one(QueueTable)
        assert str(table.get_cell("episode_0001", "state")) == "◌ provisional"
        app.engine.assess("episode_0001", make_assessment("episode_0001", score=7.9))
        await settle(pilot)
        assert str(table.get_cell("episode_0001", "state")) == "assessed"


async def test_a_decision_records_the_assessment_on_screen(tmp_path: Path) -> None:
    """The operator presses redo on the provisional assessment; the final one lands
    while the reason dialog is open: the decision is on the provisional one, the one
    the operator judged (the store keeps both)."""
    first = make_assessment("episode_0001", score=6.4)
    first.provenance.notes.append(provisional_note(True, True))
    app = make_app(tmp_path)
    async with app.run_test(size=(120, 40)) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        seen = app.engine.assess("episode_0001", first)
        await settle(pilot)
        await pilot.press("r")
        await settle(pilot)
        final = app.engine.assess("episode_0001", make_assessment("episode_0001", score=7.9))
        await settle(pilot)
        await pilot.press(*"jerky", "enter")
        await settle(pilot)
        [decision] = app.engine.store.decisions("episode_0001")
        assert final != seen
        assert (decision.action, decision.assessment_id) == ("redo", seen)
        await pilot.press("a")  # now on the final one, on screen
        await settle(pilot)
        assert app.engine.store.decisions("episode_0001")[-1].assessment_id == final


def test_a_take_left_analyzing_with_a_provisional_assessment_reads_provisional() -> None:
    """A backlog take assessed provisionally waits, ``analyzing`` in the store, for its
    model pass: the queue says what is shown, not that something is being computed."""
    from dqaf_tui.episode import EpisodeState
    from dqaf_tui.watch.queue_model import QueueRow
    from dqaf_tui.widgets.queue_table import state_cell

    first = make_assessment("episode_0001", score=6.4)
    first.provenance.notes.append(provisional_note(True, True, queued=True))
    row = QueueRow(key="episode_0001", state=EpisodeState.ANALYZING,
                   report=first.model_dump(mode="json"))
    assert str(state_cell(row, None)) == "◌ provisional"
    bare = QueueRow(key="episode_0001", state=EpisodeState.ANALYZING, report=None)
    assert str(state_cell(bare, None)) == "◌ analyzing"
