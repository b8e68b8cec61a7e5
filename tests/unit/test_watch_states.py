"""An episode found finished is queued, never ``recording``: in the engine's events, in
the store and in the queue model the screens draw.

Only the tracker's first look at the files can say an episode is being recorded; until
then it is ``discovered`` (queued). A finished recording goes from there to how it
ended (``complete``, or ``aborted`` when its recorder died long ago); a take written
while the engine watches is ``recording`` while it grows.
"""

from __future__ import annotations

import shutil
import threading
from pathlib import Path

import pytest
from recorder_fixtures import recorder_died_long_ago
from waiting import wait_for

from dqaf_tui.episode import EpisodeState
from dqaf_tui.events import Assessed, Discovered, Event, StateChanged
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.session import Session
from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.store import Store, episode_key
from dqaf_tui.watch.discovery import scan
from dqaf_tui.watch.engine import Engine
from dqaf_tui.watch.queue_model import QueueModel, QueueRow, load_rows


@pytest.fixture(scope="module")
def template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("template") / "pick can"
    simulate(out, n_good=2, n_bad=1, n_experts=1, seed=13, images=False)
    return out


class Station:
    """What the app does with the engine's events: the queue model, fed from the
    engine's threads (one lock, as the UI thread's queue serialises them), and every
    state each row went through."""

    def __init__(self) -> None:
        self.model = QueueModel()
        self.events: list[Event] = []
        self.states: dict[str, list[EpisodeState]] = {}
        self.lock = threading.Lock()

    def put(self, rows: dict[str, QueueRow]) -> None:
        with self.lock:
            for row in rows.values():
                self.model.put(row)
                self.states.setdefault(row.key, []).append(row.state)

    def __call__(self, event: Event) -> None:
        with self.lock:
            self.events.append(event)
            self.model.apply(event)
            for key, row in self.model.rows.items():
                if not self.states.get(key) or self.states[key][-1] != row.state:
                    self.states.setdefault(key, []).append(row.state)

    def of(self, kind: type, key: str | None = None) -> list:
        with self.lock:
            return [e for e in self.events if isinstance(e, kind)
                    and (key is None or e.episode == key)]


def _start(root: Path, state: Path, station: Station) -> Engine:
    engine = Engine(root, Session(), state_dir=state, on_event=station, quiet_seconds=1.0)
    station.put(load_rows(engine.store))  # what the app shows before the engine starts
    engine.start()
    return engine


def test_finished_recordings_found_at_start_are_queued_never_recording(
        tmp_path: Path, template: Path) -> None:
    root = tmp_path / "recordings"
    shutil.copytree(template, root / template.name)
    folders = list(scan(root))
    keys = {episode_key(root, d) for d in folders}
    state = tmp_path / "state"
    # an earlier run stopped while one of them was being recorded: its row says so
    stale = folders[0]
    with Store.open(state) as store:
        store.upsert_episode(episode_key(root, stale), stale, fingerprint(stale),
                             "unitree_json", state=EpisodeState.RECORDING)
    station = Station()
    engine = _start(root, state, station)
    try:
        assert wait_for(lambda: len(station.of(Assessed)) == len(keys)), station.events
    finally:
        engine.stop()
    found = station.of(Discovered)
    assert {e.episode for e in found} == keys
    assert {e.state for e in found} == {EpisodeState.DISCOVERED}, found
    for key in keys:
        states = [e.state for e in station.of(StateChanged, key)]
        assert states == [EpisodeState.COMPLETE, EpisodeState.ANALYZING], (key, states)
        shown = station.states[key]
        if key != episode_key(root, stale):
            assert EpisodeState.RECORDING not in shown, (key, shown)
        else:  # the stale row until the engine looked, then never again
            assert EpisodeState.RECORDING not in shown[1:], (key, shown)
    with Store.open(state) as store:
        assert {row.state for row in load_rows(store).values()} == {EpisodeState.ASSESSED}


def test_an_aborted_recording_found_at_start_is_never_recording(
        tmp_path: Path, template: Path) -> None:
    root = tmp_path / "recordings"
    task_dir = root / template.name
    task_dir.mkdir(parents=True)
    shutil.copy(template / "task.toml", task_dir / "task.toml")
    shutil.copytree(template / "experts", task_dir / "experts")
    folder = task_dir / "episode_0007"
    recorder_died_long_ago(folder)
    key = episode_key(root, folder)
    station = Station()
    engine = _start(root, tmp_path / "state", station)
    try:
        assert wait_for(lambda: bool(station.of(Assessed, key))), station.events
    finally:
        engine.stop()
    (found,) = station.of(Discovered, key)
    assert found.state == EpisodeState.DISCOVERED
    states = [e.state for e in station.of(StateChanged, key)]
    assert states == [EpisodeState.ABORTED, EpisodeState.ANALYZING], states
    assert EpisodeState.RECORDING not in station.states[key], station.states[key]


def test_a_take_recorded_while_watching_is_recording_while_it_grows(
        tmp_path: Path, template: Path) -> None:
    root = tmp_path / "recordings"
    task_dir = root / template.name
    task_dir.mkdir(parents=True)
    shutil.copy(template / "task.toml", task_dir / "task.toml")
    shutil.copytree(template / "experts", task_dir / "experts")
    station = Station()
    engine = _start(root, tmp_path / "state", station)
    key = f"{template.name}/episode_0042"
    try:
        assert wait_for(lambda: len(station.of(Assessed)) == 1), station.events  # the expert
        write_episode(EpisodeSpec(seed=5, images=False, duration=3.0), root / key,
                      realtime=True)
        assert wait_for(lambda: bool(station.of(Assessed, key))), station.events
    finally:
        engine.stop()
    states = [e.state for e in station.of(StateChanged, key)]
    assert states[0] == EpisodeState.RECORDING and states[-1] == EpisodeState.ANALYZING
    assert EpisodeState.RECORDING in station.states[key]


def test_the_queue_model_takes_the_state_the_engine_found() -> None:
    """A row read from the store before the engine looked (a stale ``recording``) takes
    the state of the engine's ``discovered`` event; the rest of the row stays."""
    model = QueueModel()
    model.put(QueueRow(key="e1", task="pick", state=EpisodeState.RECORDING, duration_s=4.0))
    model.apply(Discovered("e1", path="/r/e1", task="pick", state=EpisodeState.DISCOVERED))
    row = model.rows["e1"]
    assert (row.state, row.duration_s) == (EpisodeState.DISCOVERED, 4.0)
    model.apply(Discovered("e2", path="/r/e2", task="pick", state=EpisodeState.DISCOVERED))
    assert model.rows["e2"].state == EpisodeState.DISCOVERED
