"""Who recorded a take, as the store keeps it: the station's operator for a take
recorded while ``watch`` runs; nobody for one found already recorded at start-up (the
operator at the station then did not record it), so a lead's per-operator figures
count each operator's own takes. A real engine, store and recorder."""

from __future__ import annotations

import threading
from pathlib import Path

from waiting import wait_for

from dqaf_tui.events import Assessed, Event
from dqaf_tui.session import Session
from dqaf_tui.simulate import EpisodeSpec, write_episode
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.watch.engine import Engine


def test_a_take_recorded_while_watching_is_the_operators_a_found_one_nobodys(
        tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    write_episode(EpisodeSpec(seed=5, duration=6.0), root / "episode_0001")  # before
    events: list[Event] = []
    lock = threading.Lock()

    def on_event(e: Event) -> None:
        with lock:
            events.append(e)

    def assessed(key: str) -> bool:
        with lock:
            return any(isinstance(e, Assessed) and e.episode == key for e in events)

    session = Session()
    session.operator = "alice"
    engine = Engine(root, session, state_dir=tmp_path / "state", on_event=on_event,
                    quiet_seconds=0.5)
    engine.start()
    try:
        assert wait_for(lambda: assessed("episode_0001"), timeout=30)
        w = RecorderWriter(root / "episode_0002", fps=30.0)
        w.create()
        arm = [0.1, 0.2, 0.0, 0.5, 0.0, 0.0, 0.0]
        for i in range(90):
            q = {"left_arm": arm, "right_arm": [a + 0.003 * i for a in arm],
                 "left_ee": [1.0] * 6, "right_ee": [1.0] * 6}
            w.add(q, q)
        w.finish()
        assert wait_for(lambda: assessed("episode_0002"), timeout=30)
        found, recorded = engine.store.episode("episode_0001"), engine.store.episode(
            "episode_0002")
        assert found is not None and recorded is not None
        assert (found.operator, recorded.operator) == (None, "alice")
    finally:
        engine.stop()
