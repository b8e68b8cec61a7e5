"""The dialogs can be left: escape leaves the operator prompt (the station then runs
without an operator and asks at the first decision), and the quit keys quit from the
operator prompt and from the redo-reason dialog (a modal screen hides the app's own
bindings, so each dialog binds them)."""

from __future__ import annotations

from pathlib import Path

from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.keymap import parse_keymap
from dqaf_tui.screens.dialogs import OperatorPrompt, RedoReasonPrompt
from dqaf_tui.screens.queue import QueueScreen

SIZE = (80, 24)


async def _assessed(pilot, key: str = "episode_0001") -> None:
    app = pilot.app
    app.engine.discover(key, state="complete")
    app.engine.assess(key, make_assessment(key))
    await settle(pilot)


async def test_escape_leaves_the_operator_prompt_and_the_station_watches(
        tmp_path: Path) -> None:
    app = make_app(tmp_path, operator=None, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, OperatorPrompt)
        await pilot.press("escape")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen), "escape did not leave the prompt"
        assert app.operator is None and app.status.operator == ""
        assert app.engine is not None and app.engine.started, "the station watches"
        await _assessed(pilot)
        assert app.model.rows["episode_0001"].assessed


async def test_the_first_decision_without_an_operator_asks_for_the_name(
        tmp_path: Path) -> None:
    app = make_app(tmp_path, operator=None, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await pilot.press("escape")
        await settle(pilot)
        await _assessed(pilot)
        await pilot.press("a")
        await settle(pilot)
        assert isinstance(app.screen, OperatorPrompt), "a decision needs a name"
        await pilot.press("escape")  # no name: no decision
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)
        assert app.engine.store.decisions() == []
        await pilot.press("a")
        await settle(pilot)
        await pilot.press(*"cy", "enter")
        await settle(pilot)
        decision = app.engine.store.current_decision("episode_0001")
        assert decision is not None and (decision.action, decision.operator) == ("accept", "cy")
        assert app.operator == "cy" and app.session.operator == "cy"
        assert app.status.operator == "cy" and app.status.accepted == 1


async def test_the_prompt_offers_who_decided_last_and_typing_replaces_it(
        tmp_path: Path) -> None:
    """A restart asks again, with the name of the station's latest decision in the box
    and selected: enter takes it, typing another name replaces it."""
    from dqaf_tui.store import Store

    with Store.open(tmp_path / "state") as store:
        store.upsert_episode("episode_0009", tmp_path / "recordings" / "episode_0009",
                             "fp", "unitree_json")
        store.record_decision("episode_0009", "redo", "bea")
    for typed, expected in (("", "bea"), ("cy", "cy")):
        app = make_app(tmp_path, operator=None, auto_open=False)
        async with app.run_test(size=SIZE) as pilot:
            await settle(pilot)
            assert isinstance(app.screen, OperatorPrompt)
            assert app.screen.query_one("#operator").value == "bea"
            assert "enter: bea again" in str(app.screen.query_one(".hint").render())
            await pilot.press(*typed, "enter")
            await settle(pilot)
            assert isinstance(app.screen, QueueScreen)
            assert app.operator == expected and app.status.operator == expected


async def test_an_offered_name_is_text_not_markup(tmp_path: Path) -> None:
    """A name typed once is offered at every start: "[/]" in it must not be read as
    markup (it raised at start-up, every time)."""
    from dqaf_tui.store import Store

    with Store.open(tmp_path / "state") as store:
        store.upsert_episode("episode_0009", tmp_path / "recordings" / "episode_0009",
                             "fp", "unitree_json")
        store.record_decision("episode_0009", "accept", "ana[/]")
    app = make_app(tmp_path, operator=None, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, OperatorPrompt)
        assert "enter: ana[/] again" in str(app.screen.query_one(".hint").render())
        await pilot.press("enter")
        await settle(pilot)
        assert app.operator == "ana[/]"


async def test_ctrl_q_quits_from_the_operator_prompt(tmp_path: Path) -> None:
    app = make_app(tmp_path, operator=None)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, OperatorPrompt)
        await pilot.press("ctrl+q")
        await pilot.pause()
        assert app.return_code == 0, "ctrl+q did not quit"
    assert app.engine is not None and app.engine.stopped, "the engine was left running"


async def test_q_is_typed_into_the_operator_name(tmp_path: Path) -> None:
    app = make_app(tmp_path, operator=None)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await pilot.press(*"quinn", "enter")
        await settle(pilot)
        assert app.return_code is None and app.operator == "quinn"


async def test_ctrl_q_quits_from_the_redo_reason_dialog(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await _assessed(pilot)
        await pilot.press("r")
        await settle(pilot)
        assert isinstance(app.screen, RedoReasonPrompt)
        await pilot.press(*"quick", "ctrl+q")
        await pilot.pause()
        assert app.return_code == 0, "ctrl+q did not quit"
    assert app.engine.stopped, "quitting stops the engine"


async def test_a_remapped_quit_key_quits_from_the_dialogs(tmp_path: Path) -> None:
    keys = parse_keymap({"quit": "ctrl+o"})
    app = make_app(tmp_path, operator=None, keys=keys)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, OperatorPrompt)
        await pilot.press("ctrl+q")  # no longer a quit key
        await pilot.pause()
        assert app.return_code is None
        await pilot.press("ctrl+o")
        await pilot.pause()
        assert app.return_code == 0
