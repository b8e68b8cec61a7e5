"""Who recorded a take, as the store keeps it: the station's operator for a take
recorded while ``watch`` runs; nobody for one found already recorded at start-up (the
operator at the station then did not record it), so a lead's per-operator figures
count each operator's own takes. A real engine, store and recorder."""

from __future__ import annotations

from pathlib import Path

from recorder_fixtures import slow_reach
from waiting import Events, wait_for

from dqaf_tui.events import Assessed
from dqaf_tui.session import Session
from dqaf_tui.simulate import EpisodeSpec, write_episode
from dqaf_tui.watch.engine import Engine


def test_a_take_recorded_while_watching_is_the_operators_a_found_one_nobodys(
        tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    write_episode(EpisodeSpec(seed=5, duration=6.0), root / "episode_0001")  # before
    events = Events()

    def assessed(key: str) -> bool:
        return bool(events.of(Assessed, key))

    session = Session()
    session.operator = "alice"
    engine = Engine(root, session, state_dir=tmp_path / "state", on_event=events,
                    quiet_seconds=0.5)
    engine.start()
    try:
        assert wait_for(lambda: assessed("episode_0001"), timeout=30)
        slow_reach(root / "episode_0002", 90, finish=True)
        assert wait_for(lambda: assessed("episode_0002"), timeout=30)
        found, recorded = engine.store.episode("episode_0001"), engine.store.episode(
            "episode_0002")
        assert found is not None and recorded is not None
        assert (found.operator, recorded.operator) == (None, "alice")
    finally:
        engine.stop()
