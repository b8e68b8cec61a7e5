"""The watch engine on real recorder folders, a real store and real file notifications.

Episodes are written by the simulator through the recorder's byte layout, some before
the engine starts, some while it runs (frame by frame, as the recorder appends them).
"""

from __future__ import annotations

import hashlib
import shutil
import threading
import time
from pathlib import Path

import pytest
from waiting import wait_for

from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.events import Alert, Assessed, EngineError, Event, LiveUpdate, StateChanged
from dqaf_tui.session import Session
from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.unitree_json import read_unitree_episode
from dqaf_tui.store import Store
from dqaf_tui.watch.discovery import scan
from dqaf_tui.watch.engine import Engine


@pytest.fixture(scope="module")
def task_template(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("template") / "pick can"
    simulate(out, n_good=1, n_bad=1, n_experts=1, seed=11, images=False)
    return out


def _recordings(tmp_path: Path, template: Path, with_operators: bool = True) -> Path:
    root = tmp_path / "recordings"
    dest = root / template.name
    if with_operators:
        shutil.copytree(template, dest)
    else:
        dest.mkdir(parents=True)
        shutil.copy(template / "task.toml", dest / "task.toml")
        shutil.copytree(template / "experts", dest / "experts")
    return root


class Recorder:
    """Collects the engine's events from its threads."""

    def __init__(self) -> None:
        self.events: list[Event] = []
        self.lock = threading.Lock()

    def __call__(self, e: Event) -> None:
        with self.lock:
            self.events.append(e)

    def of(self, kind: type, key: str | None = None) -> list:
        with self.lock:
            return [e for e in self.events if isinstance(e, kind)
                    and (key is None or e.episode == key)]


def _engine(root: Path, tmp_path: Path, rec: Recorder, **kw) -> Engine:
    kw.setdefault("quiet_seconds", 1.0)
    return Engine(root, Session(), state_dir=tmp_path / "state", on_event=rec, **kw)


def _checksums(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and ".dqaf" not in p.parts}


@pytest.mark.parametrize("polling", [False, True], ids=["inotify", "polling"])
def test_existing_episodes_are_assessed_once_across_restarts(
        tmp_path: Path, task_template: Path, polling: bool) -> None:
    root = _recordings(tmp_path, task_template)
    n_episodes = len(list(root.rglob("data.json")))
    before = _checksums(root)
    rec = Recorder()
    eng = _engine(root, tmp_path, rec, use_polling=polling)
    eng.start()
    try:
        assert wait_for(lambda: len(rec.of(Assessed)) == n_episodes), rec.events
    finally:
        eng.stop()
    assert eng.observer_kind == ("polling" if polling else "inotify")
    rec2 = Recorder()
    eng2 = _engine(root, tmp_path, rec2, use_polling=polling)
    eng2.start()
    try:
        time.sleep(1.5)
        assert rec2.of(Assessed) == []
        for row in eng2.store.episodes():
            assert row.state == "assessed"
            assert len(eng2.store.assessment_history(row.key)) == 1
    finally:
        eng2.stop()
    assert _checksums(root) == before, "the watcher modified the recordings"


def test_live_episode_is_tracked_while_recording_and_equals_offline(
        tmp_path: Path, task_template: Path) -> None:
    root = _recordings(tmp_path, task_template, with_operators=False)
    rec = Recorder()
    eng = _engine(root, tmp_path, rec, live_every_seconds=0.2)
    eng.start()
    ep_dir = root / task_template.name / "episode_0042"
    try:
        spec = EpisodeSpec(seed=5, images=False, duration=6.0)
        write_episode(spec, ep_dir, realtime=True)
        key = f"{task_template.name}/episode_0042"
        assert wait_for(lambda: bool(rec.of(Assessed, key)), 20), rec.events
    finally:
        eng.stop()
    states = [e.state for e in rec.of(StateChanged, key)]
    assert states[0] == "recording" and "complete" in states and states[-1] == "analyzing"
    lives = rec.of(LiveUpdate, key)
    assert len(lives) >= 3, "live updates while recording"
    assert lives[-1].frames > lives[0].frames
    assert any(u.progress is not None for u in lives)
    with Store.open(tmp_path / "state") as store:
        stored = store.latest_assessment(key).report  # type: ignore[union-attr]
    session = Session()
    task, source = session.task_for(ep_dir)
    offline = assess(read_unitree_episode(ep_dir), task, session.backends_for(task),
                     session.context(source)).model_dump(mode="json")
    for field in ("metrics", "segments", "semantic_trace", "evidence", "errors", "verdict",
                  "quality", "feedback", "plan_completed"):
        assert stored[field] == offline[field], field


def test_aborted_and_broken_episodes_do_not_stop_the_others(
        tmp_path: Path, task_template: Path) -> None:
    root = _recordings(tmp_path, task_template, with_operators=False)
    task_dir = root / task_template.name
    broken = task_dir / "episode_0009"
    broken.mkdir()
    (broken / "data.json").write_text("this is not a recording")
    rec = Recorder()
    eng = _engine(root, tmp_path, rec, quiet_seconds=1.0)
    eng.start()
    try:
        # a recorder that dies after 60 frames: data.json stays unterminated
        w = RecorderWriter(task_dir / "episode_0010", fps=30.0)
        w.create()
        arm = [0.1, 0.2, 0.0, 0.5, 0.0, 0.0, 0.0]
        for i in range(60):
            q = {"left_arm": arm, "right_arm": [a + 0.002 * i for a in arm],
                 "left_ee": [1.0] * 6, "right_ee": [1.0] * 6}
            w.add(q, q)
        key = f"{task_template.name}/episode_0010"
        assert wait_for(lambda: bool(rec.of(Assessed, key)), 20), rec.events
        expert = f"{task_template.name}/experts/episode_0001"
        assert wait_for(lambda: bool(rec.of(Assessed, expert)))
        row = eng.store.episode(f"{task_template.name}/episode_0009")
        assert row is not None and row.state == "failed" and row.failure_reason
    finally:
        eng.stop()
    with Store.open(tmp_path / "state") as store:
        report = store.latest_assessment(key).report  # type: ignore[union-attr]
    assert report["episode"]["status"] == "aborted" and report["episode"]["frames"] == 60
    assert "aborted" in [e.state for e in rec.of(StateChanged, key)]


def test_a_data_json_that_is_a_folder_is_an_error_naming_it(tmp_path: Path) -> None:
    root = tmp_path / "recordings"
    (root / "pick" / "episode_0001" / "data.json").mkdir(parents=True)
    (root / "pick" / "episode_0001" / "data.json" / "stray.txt").write_text("x")
    assert list(scan(root)) == [root / "pick" / "episode_0001"], "found, not skipped"
    rec = Recorder()
    eng = _engine(root, tmp_path, rec, live=False)
    eng.start()
    try:
        assert wait_for(lambda: bool(rec.of(EngineError, "pick/episode_0001")), 10), \
            rec.events
    finally:
        eng.stop()
    (err,) = rec.of(EngineError, "pick/episode_0001")
    assert err.message == f"{root / 'pick' / 'episode_0001' / 'data.json'}: is a directory, " \
                          "not a file"
    with Store.open(tmp_path / "state") as store:
        row = store.episode("pick/episode_0001")
    assert row is not None and row.state == "failed" and row.failure_reason == err.message


def test_a_live_alert_fires_during_a_stall(tmp_path: Path, task_template: Path) -> None:
    from dqaf_tui.simulate import parse_defect

    root = _recordings(tmp_path, task_template, with_operators=False)
    rec = Recorder()
    eng = _engine(root, tmp_path, rec, live_every_seconds=0.1)
    eng.start()
    key = f"{task_template.name}/episode_0050"
    try:
        spec = EpisodeSpec(seed=8, images=False, defects=(parse_defect("stall:3-9"),))
        done = threading.Event()

        def write() -> None:
            write_episode(spec, root / key, realtime=True)
            done.set()

        threading.Thread(target=write, daemon=True).start()
        assert wait_for(lambda: any(a.metric in ("static_fraction", "stall")
                                    for a in rec.of(Alert, key)), 25), rec.events
        assert not done.is_set(), "the alert must fire while the episode is recorded"
        assert wait_for(done.is_set, 30)
    finally:
        eng.stop()
