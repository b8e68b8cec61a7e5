"""What the station says and opens by itself: the start-up backlog gives one summary and
opens nothing; a take recorded while watching opens by itself, or is announced with a
key that works where the notice shows (``l``, bound on every full screen); under a
dialog it waits for the dialog to close. Over a FakeEngine whose ``start()`` announces
the backlog as the real engine's start-up scan does."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

from tui_fakes import FakeEngine, StubSession, make_assessment, settle

from dqaf_tui.app import DqafApp
from dqaf_tui.episode import EpisodeState
from dqaf_tui.events import Discovered
from dqaf_tui.keymap import LoadedKeymap, parse_keymap
from dqaf_tui.screens.dialogs import RedoReasonPrompt
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.queue import QueueScreen

SIZE = (100, 30)


class BacklogEngine(FakeEngine):
    """Its start-up scan finds ``BACKLOG``: (key, state) pairs."""

    BACKLOG: ClassVar[list[tuple[str, str]]] = []

    def start(self) -> None:
        super().start()
        for key, state in self.BACKLOG:
            if state != "assessed":
                self.discover(key, state=state)
                continue
            # assessed in an earlier run: in the store already, announced as such
            self.store.upsert_episode(key, self.root / key, f"fp-{key}", "unitree_json",
                                      task=self.task, state="complete")
            self.store.add_assessment(key, make_assessment(key).model_dump(mode="json"),
                                      f"fp-{key}")
            self.emit(Discovered(key, path=str(self.root / key), task=self.task,
                                 state=EpisodeState.ASSESSED))


def station(tmp_path: Path, backlog: list[tuple[str, str]], keys: LoadedKeymap | None = None,
            ) -> tuple[Any, list[str]]:
    """The app over a BacklogEngine, and the list every notification's text goes to."""
    engine = type("Engine", (BacklogEngine,), {"BACKLOG": backlog})
    app = DqafApp(tmp_path / "recordings", StubSession("ana"), "ana", tmp_path / "state",
                  engine_factory=engine, keys=keys or LoadedKeymap())
    told: list[str] = []
    notify = app.notify

    def recording_notify(message: str, **kw: Any) -> None:
        told.append(message)
        notify(message, **kw)

    app.notify = recording_notify  # type: ignore[method-assign]
    return app, told


async def assessed(pilot: Any, key: str, recorded: bool = False) -> None:
    engine = pilot.app.engine
    if recorded:  # a take recorded while watching: found as it starts, recording
        engine.discover(key, state="recording")
        engine.set_state(key, "recording")
    engine.set_state(key, "complete")
    engine.assess(key, make_assessment(key))
    await settle(pilot)


async def test_the_backlog_gives_one_summary_and_opens_nothing(tmp_path: Path) -> None:
    backlog = [("e1", "discovered"), ("e2", "discovered"), ("e3", "discovered")]
    app, told = station(tmp_path, backlog)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await assessed(pilot, "e1")
        await assessed(pilot, "e2")
        assert not [t for t in told if "found" in t], "the summary came before the end"
        app.engine.set_state("e3", "failed", "holds no complete frame")
        app.engine.error("e3", "holds no complete frame")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen), "a backlog episode opened by itself"
        assert told == ["3 episodes found, 1 could not be assessed: n/p to step, "
                        "enter to open"], told
        assert app.model.rows["e3"].state == "failed", "the queue says which failed"

        await assessed(pilot, "e4", recorded=True)  # recorded while watching: opens
        assert isinstance(app.screen, EpisodeScreen) and app.screen.key == "e4"
        assert len([t for t in told if "found" in t]) == 1


async def test_a_restart_with_everything_assessed_says_so_once(tmp_path: Path) -> None:
    keys = parse_keymap({"next": "j", "previous": "k"})
    app, told = station(tmp_path, [("e1", "assessed"), ("e2", "assessed")], keys)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert told == ["2 episodes found and assessed: j/k to step, enter to open"]
        assert isinstance(app.screen, QueueScreen)


async def test_a_take_recorded_while_watching_over_an_undecided_one_is_announced(
        tmp_path: Path) -> None:
    app, told = station(tmp_path, [])
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await assessed(pilot, "e1", recorded=True)
        assert isinstance(app.screen, EpisodeScreen) and app.screen.key == "e1"
        await assessed(pilot, "e2", recorded=True)
        assert app.screen.key == "e1", "the undecided episode was taken away"
        assert told == ["e2 is assessed: l opens it"], told
        await pilot.press("l")  # the key the notice offers works on the episode screen
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen) and app.screen.key == "e2"


async def test_a_take_assessed_under_a_dialog_opens_when_it_closes(tmp_path: Path) -> None:
    app, told = station(tmp_path, [("e1", "discovered")])
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await assessed(pilot, "e1")  # the backlog: stays on the queue
        assert isinstance(app.screen, QueueScreen)
        await pilot.press("r")
        await settle(pilot)
        assert isinstance(app.screen, RedoReasonPrompt)
        await assessed(pilot, "e2", recorded=True)
        assert isinstance(app.screen, RedoReasonPrompt), "it opened over the dialog"
        assert not [t for t in told if "e2" in t], "announced where l cannot work"
        await pilot.press("escape")
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen) and app.screen.key == "e2"


async def test_the_same_engine_error_is_told_once_while_shown(tmp_path: Path) -> None:
    app, told = station(tmp_path, [])
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        for _ in range(5):  # a bad task file beside the recordings: once per episode
            app.engine.error(None, "task.toml: unknown key 'bogus'")
        await settle(pilot)
        assert told == ["task.toml: unknown key 'bogus'"], told
