"""The TUI test doubles themselves: events from another thread, assessments that
round-trip through JSON."""

from __future__ import annotations

import threading
from pathlib import Path

from tui_fakes import FakeEngine, make_assessment

from dqaf_tui.events import Event
from dqaf_tui.report import Assessment


def test_fake_engine_raises_events_from_another_thread(tmp_path: Path) -> None:
    seen: list[tuple[str, bool]] = []
    main = threading.get_ident()

    def on_event(ev: Event) -> None:
        seen.append((ev.kind, threading.get_ident() != main))

    engine = FakeEngine(tmp_path, None, state_dir=tmp_path / "state", on_event=on_event)
    engine.discover("episode_0001")
    engine.assess("episode_0001", make_assessment("episode_0001"))
    assert seen == [("discovered", True), ("assessed", True)]
    assert engine.store.latest_assessment("episode_0001") is not None
    engine.stop()


def test_made_assessment_round_trips_through_json() -> None:
    a = make_assessment("episode_0001")
    assert Assessment.model_validate(a.model_dump(mode="json")) == a
    assert [s.status["gripper_chatter"] for s in a.segments].count("exceed") == 2
