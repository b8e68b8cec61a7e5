"""Keys: help lists the focused screen's keys, filter and sort, remapping from the
config file, next/previous, the command palette."""

from __future__ import annotations

from pathlib import Path

from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.keymap import DEFAULT_KEYS, load_keymap, parse_keymap
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.help import HelpScreen
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.widgets.queue_table import QueueTable

SIZE = (100, 34)
KEYS = ("episode_0001", "episode_0002", "episode_0003")


async def fill(app, pilot, keys=KEYS) -> None:
    await settle(pilot)
    for key in keys:
        app.engine.discover(key, state="complete")
        app.engine.assess(key, make_assessment(key, score=2.0 + 2.5 * int(key[-1])))
    await settle(pilot)


async def test_help_lists_the_keys_of_the_screen_it_was_opened_on(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        await pilot.press("f1")
        await settle(pilot)
        assert isinstance(app.screen, HelpScreen)
        queue_help = {desc: keys for keys, desc, _ in app.screen.rows}
        assert {"Accept", "Redo", "Undo", "Filter", "Sort", "Open", "Help", "Quit"} \
            <= queue_help.keys()
        assert queue_help["Accept"] == "a" and "?" in queue_help["Help"]
        await pilot.press("escape", "enter")
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen)
        await pilot.press("question_mark")
        await settle(pilot)
        episode_help = {desc for _, desc, _ in app.screen.rows}
        assert {"Accept", "Next", "Prev", "Back"} <= episode_help
        assert "Filter" not in episode_help
        moving = str(app.screen.query_one("#help-navigation").render())
        assert "tab" in moving and "PageDown" in moving, "how to reach a scrolled part"
        verdicts = str(app.screen.query_one("#help-verdicts").render())
        assert "PASS, N things to fix" in verdicts and "near" in verdicts, \
            "why a take with a major item still passes, and what near means"


async def test_filter_shows_only_matching_episodes(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        table = app.screen.query_one(QueueTable)
        assert table.row_count == 3
        await pilot.press("slash", *"0002")
        await settle(pilot)
        assert table.row_count == 1 and table.current_key == "episode_0002"
        await pilot.press("enter")  # keep the filter, back to the table
        await settle(pilot)
        assert table.has_focus and table.row_count == 1
        await pilot.press("escape")
        await settle(pilot)
        assert table.row_count == 3
        await pilot.press("slash", *"fail")  # words match the verdict too
        await settle(pilot)
        assert table.row_count == 1 and table.current_key == "episode_0001"


async def test_sort_cycles_through_orders(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        table = app.screen.query_one(QueueTable)

        def order() -> list[str]:
            return [str(table.get_row_at(i)[0]) for i in range(table.row_count)]

        assert order() == ["episode_0003", "episode_0002", "episode_0001"]  # newest first
        await pilot.press("s")
        await settle(pilot)
        assert app.model.sort == "oldest" and order() == list(KEYS)


async def test_remapped_key_from_the_config_file_works(tmp_path: Path) -> None:
    config = tmp_path / "config.toml"
    config.write_text('[keys]\naccept = "A"\nnext = "j"\n', encoding="utf-8")
    app = make_app(tmp_path, auto_open=False, keys=load_keymap(config))
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        await pilot.press("a")
        await settle(pilot)
        assert app.engine.store.decisions() == [], "the old key no longer accepts"
        await pilot.press("j", "A")
        await settle(pilot)
        decision = app.engine.store.current_decision("episode_0002")
        assert decision is not None and decision.action == "accept"
        await pilot.press("f1")
        await settle(pilot)
        assert dict((d, k) for k, d, _ in app.screen.rows)["Accept"] == "A"


def test_keymap_problems_are_reported_not_fatal(tmp_path: Path) -> None:
    loaded = parse_keymap({"acept": "x", "redo": 3, "undo": " U , ctrl+z "})
    assert loaded.keys == {"undo": "U,ctrl+z"}
    assert len(loaded.problems) == 2 and "acept" in loaded.problems[0]
    broken = tmp_path / "bad.toml"
    broken.write_text("[keys\n", encoding="utf-8")
    assert load_keymap(broken).problems and not load_keymap(broken).keys
    assert load_keymap(tmp_path / "missing.toml").keys == {}
    assert set(DEFAULT_KEYS) >= {"accept", "redo", "undo", "next", "previous", "help"}


async def test_next_and_previous_step_through_the_queue(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        await pilot.press("enter")
        await settle(pilot)
        screen = app.screen
        assert isinstance(screen, EpisodeScreen) and screen.key == "episode_0003"
        await pilot.press("n")
        await settle(pilot)
        assert screen.detail is not None and screen.detail.row.key == "episode_0002"
        await pilot.press("n", "n")  # past the end: stays on the last one
        await settle(pilot)
        assert screen.detail.row.key == "episode_0001"
        await pilot.press("p")
        await settle(pilot)
        assert screen.detail.row.key == "episode_0002"
        await pilot.press("escape")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)


async def test_command_palette_accepts_and_opens_latest(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        await pilot.press("ctrl+p", *"open latest")
        await settle(pilot)
        await pilot.press("enter")
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen) and app.screen.key == "episode_0003"
        await pilot.press("ctrl+p", *"accept episode")
        await settle(pilot)
        await pilot.press("enter")
        await settle(pilot)
        decision = app.engine.store.current_decision("episode_0003")
        assert decision is not None and decision.action == "accept"


def test_a_remap_onto_another_bindings_key_is_refused_naming_both() -> None:
    loaded = parse_keymap({"accept": "r"})
    assert "accept" not in loaded.keys, "Redo would silently lose r"
    assert len(loaded.problems) == 1
    assert "keys.accept" in loaded.problems[0] and "redo" in loaded.problems[0]
    swapped = parse_keymap({"accept": "r", "redo": "a"})
    assert swapped.keys == {"accept": "r", "redo": "a"} and not swapped.problems
    several = parse_keymap({"next": "j,s", "undo": "U"})
    assert several.keys == {"undo": "U"} and "sort" in several.problems[0]


async def test_a_refused_remap_leaves_redo_on_its_key(tmp_path: Path) -> None:
    config = tmp_path / "config.toml"
    config.write_text('[keys]\naccept = "r"\n', encoding="utf-8")
    app = make_app(tmp_path, auto_open=False, keys=load_keymap(config))
    async with app.run_test(size=SIZE) as pilot:
        await fill(app, pilot)
        await pilot.press("a")
        await settle(pilot)
        decision = app.engine.store.current_decision("episode_0003")
        assert decision is not None and decision.action == "accept"
