"""Snapshots of the queue and episode screens at 80x24 and 120x40, on fixed data.

The store is filled before the app starts (a clock ticking 1 ms per row keeps the
order fixed); the displayed folder is a fixed path that need not exist. The episode
shown (``episode_0002``) is a real sample take assessed by the real pipeline, so its
screen has the per-step traces and both camera frames read from the recordings (the
snapshot is taken once they are drawn). Update them with
``pytest tests/tui/test_tui_snapshots.py --snapshot-update`` and look at the SVGs.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from sample_assessments import sample_assessment
from tui_fakes import FixedClock, make_app, make_assessment, settle

from dqaf_tui.events import LiveUpdate
from dqaf_tui.store import Store

ROOT = Path("/station/recordings/pick_can")
SCORES = {"episode_0001": 8.2, "episode_0002": 6.4, "episode_0003": 3.1}


def fill(state: Path) -> None:
    with Store.open(state, clock=FixedClock()) as store:
        for key, score in SCORES.items():
            store.upsert_episode(key, ROOT / key, f"fp-{key}", "unitree_json",
                                 task="pick_can", state="complete")
            a = (sample_assessment("episode_0001") if key == "episode_0002" else
                 make_assessment(key, score=score, chatter=1.0 + score / 2))
            store.add_assessment(key, a.model_dump(mode="json"), f"fp-{key}")
        store.record_decision("episode_0001", "accept", "ana", task="pick_can")
        store.upsert_episode("episode_0004", ROOT / "episode_0004", "fp-4", "unitree_json",
                             task="pick_can", state="recording")


def app_for(tmp_path: Path):
    fill(tmp_path / "state")
    return make_app(tmp_path, root=ROOT, auto_open=False)


async def show_queue(pilot) -> None:
    await settle(pilot)
    trace = [(t * 0.5, min(44.0, t * 3.0)) for t in range(1, 16)]
    pilot.app.bridge.on_event(LiveUpdate("episode_0004", frames=225, duration_s=7.5,
                                         progress=44.0, subtask=3,
                                         subtask_name="Lift the can", trace=trace))
    await settle(pilot)


async def show_episode(pilot) -> None:
    from dqaf_tui.widgets.frame_view import FrameView
    from dqaf_tui.widgets.telemetry_traces import TelemetryTraces

    await settle(pilot)
    await pilot.press("down", "down", "enter")  # episode_0002: a real take
    await settle(pilot)

    def drawn() -> bool:
        screen = pilot.app.screen
        return (bool(screen.query_one(TelemetryTraces).traces)
                and all(" at " in f.caption for f in screen.query(FrameView)))

    for _ in range(300):  # traces and frames are read in thread workers
        if drawn():
            break
        await pilot.pause(0.1)
    assert drawn()
    await settle(pilot)


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_queue_screen(snap_compare, tmp_path: Path, size: tuple[int, int]) -> None:
    assert snap_compare(app_for(tmp_path), terminal_size=size, run_before=show_queue)


@pytest.mark.parametrize("size", [(80, 24), (120, 40)], ids=["80x24", "120x40"])
def test_episode_screen(snap_compare, tmp_path: Path, size: tuple[int, int]) -> None:
    assert snap_compare(app_for(tmp_path), terminal_size=size, run_before=show_episode)
