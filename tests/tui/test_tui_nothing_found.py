"""The station over the real engine on a folder with nothing to watch: one notice says
why the queue is empty (and, for a LeRobot dataset, which command assesses it), and the
status bar names the backends instead of ``starting``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tui_fakes import settle

from dqaf_tui.app import DqafApp
from dqaf_tui.session import Session
from dqaf_tui.widgets.status_bar import status_text


def station(root: Path, state: Path) -> tuple[Any, list[tuple[str, str]]]:
    app = DqafApp(root, Session(), "ana", state)
    told: list[tuple[str, str]] = []
    notify = app.notify

    def recording_notify(message: str, **kw: Any) -> None:
        told.append((message, kw.get("severity", "information")))
        notify(message, **kw)

    app.notify = recording_notify  # type: ignore[method-assign]
    return app, told


async def test_an_empty_folder_and_a_lerobot_dataset_say_why_nothing_is_queued(
        tmp_path: Path) -> None:
    empty = tmp_path / "recordings"
    empty.mkdir()
    dataset = tmp_path / "dataset"
    (dataset / "meta").mkdir(parents=True)
    (dataset / "meta" / "info.json").write_text("{}")
    for root, severity, words in ((empty, "information", "no recordings in"),
                                  (dataset, "warning", "is a LeRobot dataset")):
        app, told = station(root, tmp_path / f"state-{root.name}")
        async with app.run_test(size=(100, 30)) as pilot:
            for _ in range(100):  # the engine starts on a thread of its own
                await settle(pilot)
                if told:
                    break
                await pilot.pause(0.05)
            (message, level), = told
            assert words in message and level == severity, told
            bar = status_text(app.status).plain
            assert "starting" not in bar and "telemetry only (models off)" in bar, bar
            assert not app.model.rows
