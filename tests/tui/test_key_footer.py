"""KeyFooter shows exactly what Textual's stock Footer shows, on every screen and state.

KeyFooter (``dqaf_tui/widgets/key_footer.py``) decides by itself when to recompose and
dims keys in place through Textual's private ``FooterKey._disabled``; Textual is pinned
for it (``pyproject.toml``). Here a stock ``Footer`` is mounted beside it on each screen
and both are compared key by key (key, key shown, description, action, tooltip,
enabled or dimmed, groups' labels) after each change of screen, focus, decision and
key map: a key KeyFooter dropped, added, left stale or dimmed wrongly fails the test.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from textual.widgets import Footer
from textual.widgets._footer import FooterKey, FooterLabel
from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.operator import OperatorScreen
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.widgets.key_footer import KeyFooter

SIZE = (120, 40)
STOCK = "stock-footer"


def keys_of(footer: Footer) -> list[tuple[Any, ...]]:
    """What ``footer`` shows, in order: each key with its state, each group's label."""
    out: list[tuple[Any, ...]] = []
    for w in footer.walk_children():
        if isinstance(w, FooterKey):
            # ``_disabled`` is what a click obeys (a disabled key rings the bell); read
            # without a default so a renamed attribute fails here, not at the station
            out.append((w.key, w.key_display, w.description, w.action, str(w.tooltip or ""),
                        w.has_class("-disabled"), w._disabled))
        elif isinstance(w, FooterLabel):
            out.append(("label", str(w.render())))
    return out


async def same_as_stock(pilot: Any) -> list[tuple[Any, ...]]:
    """Mount a stock Footer on the current screen (once), let both settle, compare."""
    screen = pilot.app.screen
    if not screen.query(f"#{STOCK}"):
        await screen.mount(Footer(id=STOCK))
        screen.refresh_bindings()
    await settle(pilot)
    mine, stock = keys_of(screen.query_one(KeyFooter)), keys_of(screen.query_one(f"#{STOCK}"))
    assert mine == stock, f"{type(screen).__name__}: KeyFooter {mine} != Footer {stock}"
    assert mine, "no keys shown at all"
    return mine


async def test_key_footer_shows_the_stock_footers_keys_everywhere(tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)
        await same_as_stock(pilot)  # empty queue: nothing to decide
        for key in ("episode_0001", "episode_0002"):
            app.engine.discover(key, state="complete")
            app.engine.assess(key, make_assessment(key))
        await same_as_stock(pilot)  # rows, a cursor on one

        await pilot.press("enter")
        assert isinstance(app.screen, EpisodeScreen)
        undecided = await same_as_stock(pilot)
        await pilot.press("a")  # accepted: undo enabled, dimmed keys change in place
        decided = await same_as_stock(pilot)
        assert decided != undecided, "the decision changed no key's state"
        await pilot.press("n")  # an undecided episode again
        assert await same_as_stock(pilot) == undecided
        await pilot.press("tab")  # focus moves: the focused widget's keys join
        await same_as_stock(pilot)

        app.set_keymap({"next": "j", "accept": "A"})  # remapped keys recompose
        remapped = await same_as_stock(pilot)
        assert any(k[0] == "A" for k in remapped)

        await pilot.press("escape")
        assert isinstance(app.screen, QueueScreen)
        await same_as_stock(pilot)
        await pilot.press("o")
        assert isinstance(app.screen, OperatorScreen)
        await same_as_stock(pilot)
