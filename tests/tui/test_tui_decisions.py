"""The operator TUI end to end over a real store: episodes appear, assessments open,
decisions are recorded (append-only) and survive a restart."""

from __future__ import annotations

from pathlib import Path

from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.screens.dialogs import OperatorPrompt, RedoReasonPrompt
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.widgets.queue_table import QueueTable

SIZE = (100, 34)


async def test_episode_appears_then_its_assessment_opens(tmp_path: Path) -> None:
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001")
        await settle(pilot)
        table = app.screen.query_one(QueueTable)
        assert table.row_count == 1
        assert "rec" in str(table.get_cell("episode_0001", "state"))
        app.engine.set_state("episode_0001", "complete")
        app.engine.assess("episode_0001", make_assessment("episode_0001", score=6.4))
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen)
        assert app.screen.key == "episode_0001"
        assert app.screen.assessment is not None
        assert app.screen.assessment.quality.score == 6.4


async def test_accept_undo_and_redo_with_reason_are_recorded(tmp_path: Path) -> None:
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        engine = app.engine
        (engine.root / "episode_0001").mkdir(parents=True)
        engine.discover("episode_0001", state="complete")
        engine.assess("episode_0001", make_assessment("episode_0001"))
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen)

        await pilot.press("a")
        await settle(pilot)
        accept = engine.store.current_decision("episode_0001")
        assert accept is not None and accept.action == "accept"
        assert (accept.operator, accept.task, accept.feedback_shown) == ("ana", "pick_can", True)
        assert "ACCEPT" in str(app.screen.query_one("#score").render())

        await pilot.press("u")
        await settle(pilot)
        assert engine.store.current_decision("episode_0001") is None

        await pilot.press("r")
        await settle(pilot)
        assert isinstance(app.screen, RedoReasonPrompt)
        await pilot.press(*"dropped the can", "enter")
        await settle(pilot)
        redo = engine.store.current_decision("episode_0001")
        assert redo is not None and (redo.action, redo.reason) == ("redo", "dropped the can")
        assert [d.action for d in engine.store.decisions("episode_0001")] == \
            ["accept", "undo", "redo"]
        assert (engine.root / "episode_0001").is_dir(), "a redo keeps the episode on disk"
        assert app.status.redo == 1 and app.status.accepted == 0


async def test_redo_prompt_cancelled_records_nothing(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        app.engine.assess("episode_0001", make_assessment("episode_0001"))
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)
        await pilot.press("r")
        await settle(pilot)
        await pilot.press("escape")
        await settle(pilot)
        assert app.engine.store.decisions() == []


async def test_decision_from_queue_without_feedback_seen(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        app.engine.assess("episode_0001", make_assessment("episode_0001"))
        await settle(pilot)
        await pilot.press("a")
        await settle(pilot)
        decision = app.engine.store.current_decision("episode_0001")
        assert decision is not None and decision.feedback_shown is False
        assert "accept" in str(app.screen.query_one(QueueTable).get_cell("episode_0001",
                                                                          "decision"))


async def test_restarted_app_shows_the_decisions_again(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        for key in ("episode_0001", "episode_0002"):
            app.engine.discover(key, state="complete")
            app.engine.assess(key, make_assessment(key))
        await settle(pilot)
        await pilot.press("a", "down", "r")
        await settle(pilot)
        await pilot.press("enter")
        await settle(pilot)
    assert app.engine.stopped

    again = make_app(tmp_path, auto_open=False)
    async with again.run_test(size=SIZE) as pilot:
        await settle(pilot)
        table = again.screen.query_one(QueueTable)
        assert table.row_count == 2
        assert "accept" in str(table.get_cell("episode_0002", "decision"))
        assert "redo" in str(table.get_cell("episode_0001", "decision"))
        assert (again.status.accepted, again.status.redo) == (1, 1)


async def test_accept_is_disabled_without_an_assessment(tmp_path: Path) -> None:
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="recording")
        await settle(pilot)
        screen = app.screen
        assert screen.check_action("accept", ()) is None
        assert screen.check_action("redo", ()) is None
        await pilot.press("a", "r")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen), "no redo prompt without an assessment"
        await pilot.press("enter")
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen)
        assert app.screen.check_action("accept", ()) is None
        await pilot.press("a")
        await settle(pilot)
        assert app.engine.store.decisions() == []


async def test_operator_is_asked_when_missing(tmp_path: Path) -> None:
    app = make_app(tmp_path, operator=None)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, OperatorPrompt)
        assert app.engine is not None and app.engine.started, \
            "watching waits for no name"
        await pilot.press(*"bo", "enter")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)
        assert app.operator == "bo" and app.session.operator == "bo"
        assert app.engine is not None and app.engine.started
        assert app.status.operator == "bo"
