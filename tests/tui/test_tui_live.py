"""While recording: the live panel grows, alerts show, live updates are coalesced;
errors become notifications and row text, never a crash."""

from __future__ import annotations

import threading
from pathlib import Path

from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.events import LiveUpdate
from dqaf_tui.screens.bridge import EngineBridge
from dqaf_tui.screens.messages import EngineEvent, LiveTick
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.widgets.live_panel import LivePanel
from dqaf_tui.widgets.progress_trace import ProgressTrace
from dqaf_tui.widgets.queue_table import QueueTable

SIZE = (100, 34)


async def test_live_panel_follows_the_recording(tmp_path: Path) -> None:
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        panel = app.screen.query_one(LivePanel)
        assert not panel.display, "nothing recorded yet"
        app.engine.discover("episode_0001")
        app.engine.live("episode_0001", 3.0, 20.0, subtask=1)
        app.engine.live("episode_0001", 6.0, 40.0, subtask=2)
        app.engine.alert("episode_0001", "gripper_chatter", "chatter burst")
        await settle(pilot)
        assert panel.display
        title = str(panel.query_one("#live-title").render())
        assert "6.0 s" in title and "subtask 2" in title and "Grasp the can" in title
        assert "chatter: chatter burst" in str(panel.query_one("#live-alerts").render())
        assert len(panel.query_one(ProgressTrace)._points) == 12
        state = str(app.screen.query_one(QueueTable).get_cell("episode_0001", "state"))
        assert "40%" in state
        assert "episode_0001" in app.status.live
        # listed by the live panel: no toast over it
        assert not any("chatter burst" in n.message for n in app._notifications)

        app.engine.discover("episode_0000")  # another screen over the queue: toasted
        app.engine.set_state("episode_0000", "complete")
        app.engine.assess("episode_0000", make_assessment("episode_0000"))
        await settle(pilot)
        app.open_episode("episode_0000")
        await settle(pilot)
        assert not isinstance(app.screen, QueueScreen)
        app.engine.alert("episode_0001", "gripper_chatter", "second burst")
        await settle(pilot)
        assert any(n.message == "chatter: second burst" for n in app._notifications)
        app.pop_screen()
        await settle(pilot)

        app.engine.set_state("episode_0001", "complete")
        await settle(pilot)
        assert not panel.display and app.status.live == ""


def test_bridge_coalesces_live_updates_from_many_threads() -> None:
    posted: list[object] = []

    class Target:
        def post_message(self, message: object) -> bool:
            posted.append(message)
            return True

    bridge = EngineBridge(Target())  # type: ignore[arg-type]

    def record(n: int) -> None:
        for i in range(200):
            bridge.on_event(LiveUpdate(f"episode_{n}", frames=i, duration_s=i / 30))

    threads = [threading.Thread(target=record, args=(n,)) for n in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [type(m) for m in posted] == [LiveTick], "one tick however many updates"
    live = bridge.take_live()
    assert sorted(live) == [f"episode_{n}" for n in range(4)]
    assert all(u.frames == 199 for u in live.values()), "the newest update wins"
    bridge.on_event(LiveUpdate("episode_0", frames=200, duration_s=7.0))
    assert [type(m) for m in posted] == [LiveTick, LiveTick], "re-armed after take_live"
    bridge.close()
    bridge.on_event(LiveUpdate("episode_0", frames=201, duration_s=7.1))
    assert len(posted) == 2 and bridge.take_live() == {}


def test_bridge_posts_other_events_one_by_one() -> None:
    from dqaf_tui.events import StateChanged

    posted: list[object] = []

    class Target:
        def post_message(self, message: object) -> bool:
            posted.append(message)
            return True

    bridge = EngineBridge(Target())  # type: ignore[arg-type]
    bridge.on_event(StateChanged("e1", state="complete"))
    bridge.on_event(StateChanged("e1", state="analyzing"))
    assert [m.event.state for m in posted if isinstance(m, EngineEvent)] == \
        ["complete", "analyzing"]


async def test_errors_show_as_notifications_and_in_the_row(tmp_path: Path) -> None:
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        app.engine.set_state("episode_0001", "failed", "data.json is empty")
        app.engine.error(None, "model server at 127.0.0.1:11434 vanished")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)
        table = app.screen.query_one(QueueTable)
        assert "failed" in str(table.get_cell("episode_0001", "state"))
        assert "data.json is empty" in str(table.get_cell("episode_0001", "verdict"))
        messages = [n.message for n in app._notifications]
        assert "data.json is empty" in messages
        assert any("vanished" in m for m in messages)
        # the next episode is still assessed and opened
        app.engine.discover("episode_0002", state="complete")
        app.engine.assess("episode_0002", make_assessment("episode_0002"))
        await settle(pilot)
        assert app.screen.query_one("#score") is not None


async def test_unreadable_report_is_shown_as_such(tmp_path: Path) -> None:
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        store = app.engine.store
        store.upsert_episode("episode_0001", tmp_path / "e1", "fp", "unitree_json",
                             state="complete")
        store.add_assessment("episode_0001", {"schema_version": 1, "quality": "?"}, "fp")
        app.open_episode("episode_0001")
        await settle(pilot)
        assert "unreadable report" in str(app.screen.query_one("#score").render())
        assert app.screen.check_action("accept", ()) is None
