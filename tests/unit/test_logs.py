"""The log file in the state folder (``dqaf_tui.logs``, ``dqaf_tui.commands.state_log``).

A real exception inside the engine's assessment of one episode reaches the log with its
traceback while the others are assessed, and so does a model call the fallback
replaces (once per kind); setting the log up is idempotent and undone without leaking
handlers; a log that cannot be written never breaks a command, is said once on stderr
by the commands without a TUI and never by the TUI; without a log the package prints
nothing at all.
"""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from waiting import wait_for

import dqaf_tui.analysis.pipeline as pipeline
from dqaf_tui.cli import main
from dqaf_tui.commands.state_log import state_log
from dqaf_tui.events import Assessed, Event, StateChanged
from dqaf_tui.logs import BACKUPS, LOG_NAME, MAX_BYTES, logging_to, start_logging, stop_logging
from dqaf_tui.session import Session
from dqaf_tui.simulate import simulate
from dqaf_tui.watch.engine import Engine


def installed() -> list[logging.Handler]:
    return [h for h in logging.getLogger().handlers if type(h).__name__ == "_StateLog"]


@pytest.fixture(scope="module")
def task_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("rec") / "pick"
    simulate(out, n_good=2, n_bad=0, n_experts=1, seed=5, images=False)
    return out




def test_an_exception_in_one_assessment_is_logged_with_its_traceback(
        task_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real_assess = pipeline.assess
    bad = "pick/episode_0001"

    def assess(episode, *args, **kwargs):
        if episode.path.name == "episode_0001" and episode.path.parent.name == "pick":
            raise ZeroDivisionError("boom in the metrics")
        return real_assess(episode, *args, **kwargs)

    monkeypatch.setattr(pipeline, "assess", assess)
    events: list[Event] = []
    lock = threading.Lock()

    def on_event(e: Event) -> None:
        with lock:
            events.append(e)

    def assessed() -> set[str | None]:
        with lock:
            return {e.episode for e in events if isinstance(e, Assessed)}

    state = tmp_path / "state"
    n_episodes = len(list(task_dir.rglob("data.json")))
    with logging_to(state) as log:
        assert log == state / LOG_NAME
        engine = Engine(task_dir.parent, Session(), state_dir=state, on_event=on_event,
                        quiet_seconds=0.5, live=False)
        engine.start()
        try:
            assert wait_for(lambda: len(assessed()) == n_episodes - 1), events
            assert wait_for(lambda: engine.idle())
        finally:
            engine.stop()
    assert bad not in assessed()
    assert any(isinstance(e, StateChanged) and e.episode == bad and e.state == "failed"
               for e in events)
    text = log.read_text()
    assert f"assessing {bad} failed: ZeroDivisionError: boom in the metrics" in text
    assert "Traceback (most recent call last)" in text
    assert 'raise ZeroDivisionError("boom in the metrics")' in text  # the raising line
    assert "watching " in text and "stopped watching" in text and "backends:" in text
    assert not installed()


def test_setup_is_idempotent_and_undone(tmp_path: Path) -> None:
    package = logging.getLogger("dqaf_tui")
    level = package.level
    first = start_logging(tmp_path / "a")
    try:
        assert start_logging(tmp_path / "a") == first
        (handler,) = installed()
        assert handler.maxBytes == MAX_BYTES and handler.backupCount == BACKUPS
        assert package.getEffectiveLevel() <= logging.INFO
        logging.getLogger("dqaf_tui.x").info("once")
        assert start_logging(tmp_path / "b") == tmp_path / "b" / LOG_NAME  # moves, not adds
        assert len(installed()) == 1
    finally:
        stop_logging()
    assert not installed() and package.level == level
    assert (tmp_path / "a" / LOG_NAME).read_text().count("once") == 1
    stop_logging()  # nothing installed: nothing to do

    with pytest.raises(RuntimeError), logging_to(tmp_path / "c"):
        raise RuntimeError
    assert not installed()


def test_a_log_that_cannot_be_opened_is_said_once_and_nothing_else_changes(
        tmp_path: Path) -> None:
    (tmp_path / LOG_NAME).mkdir()  # fails even for root, unlike a read-only folder
    said: list[str] = []
    assert start_logging(tmp_path, warn=said.append) is None
    assert not installed() and len(said) == 1 and str(tmp_path / LOG_NAME) in said[0]
    logging.getLogger("dqaf_tui.x").error("goes nowhere")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_state_folder(tmp_path: Path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        said: list[str] = []
        with logging_to(folder, warn=said.append) as log:
            assert log is None and len(said) == 1
    finally:
        folder.chmod(0o755)


def test_a_command_runs_without_its_log_and_says_so_once(
        task_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    state = tmp_path / "state"
    (state / LOG_NAME).mkdir(parents=True)
    assert main(["export", str(task_dir), "--state-dir", str(state), "--no-vlm"]) == 0
    out, err = capsys.readouterr()
    assert len(out.splitlines()) == len(list(task_dir.rglob("data.json"))), out
    assert err.count("cannot write the log") == 1, err
    assert "Traceback" not in err and not installed()


def test_a_command_logs_its_run_in_its_state_folder(
        task_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    state = tmp_path / "state"
    assert main(["export", str(task_dir), "--state-dir", str(state), "--no-vlm"]) == 0
    assert "cannot write the log" not in capsys.readouterr().err
    text = (state / LOG_NAME).read_text()
    assert f"dqaf-tui export {task_dir}: started" in text
    assert "dqaf-tui export: finished (exit status 0)" in text
    assert not installed()


def test_no_log_and_no_state_folder_for_a_folder_that_does_not_exist(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "missing"
    assert main(["report", str(missing), "--no-vlm"]) == 2
    assert not missing.exists() and not installed()
    assert "cannot write the log" not in capsys.readouterr().err


def test_the_tui_is_never_told_on_the_terminal(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    state = tmp_path / "state"
    (state / LOG_NAME).mkdir(parents=True)
    for headless, said in ((False, ""), (True, "cannot write the log")):
        args = argparse.Namespace(dir=tmp_path, state_dir=state, headless=headless)
        with state_log(args) as log:
            assert log is None
        assert said in capsys.readouterr().err
        assert not installed()


def test_without_a_log_nothing_is_printed() -> None:
    code = ("import logging, dqaf_tui\n"
            "try:\n    1 / 0\nexcept ZeroDivisionError:\n"
            "    logging.getLogger('dqaf_tui.watch.engine').exception('boom')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stderr == "" and proc.stdout == ""


class _Crashing:
    name = "vlm:crash"

    def update(self, episode, task, t):
        raise KeyError("no such field in the answer")


class _Steady:
    name = "kinematic"

    def update(self, episode, task, t):
        from dqaf_tui.report import SemanticUpdate

        return SemanticUpdate(t=t, progress=10.0, subtask=1, completion=10.0)


def test_a_model_call_replaced_by_the_fallback_is_logged_once_with_its_traceback(
        caplog: pytest.LogCaptureFixture) -> None:
    from types import SimpleNamespace

    from dqaf_tui.episode import EpisodeState
    from dqaf_tui.llm.fallback import FallbackSemantic

    backend = FallbackSemantic(_Crashing(), _Steady(), max_failures=5)
    episode = SimpleNamespace(id="ep1", status=EpisodeState.COMPLETE)
    with caplog.at_level(logging.INFO, logger="dqaf_tui"):
        for t in (1.0, 2.0, 3.0):
            assert backend.update(episode, None, t).source == "kinematic"  # type: ignore[arg-type]
    (record,) = [r for r in caplog.records if r.name == "dqaf_tui.llm.fallback"]
    assert record.levelno == logging.ERROR and "ep1 at t = 1 s" in record.getMessage()
    assert record.exc_info is not None and record.exc_info[0] is KeyError


def test_a_log_that_stops_taking_lines_costs_them_and_one_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The disk fills up under a running command: ``/dev/full`` takes the file's open
    but fails every write. No traceback reaches the terminal, ``warn`` hears it once,
    and stopping the log (which flushes) does not raise."""
    if not Path("/dev/full").exists():
        pytest.skip("no /dev/full on this system")
    (tmp_path / "state").mkdir()
    (tmp_path / "state" / LOG_NAME).symlink_to("/dev/full")
    told: list[str] = []
    assert start_logging(tmp_path / "state", warn=told.append) is not None
    try:
        log = logging.getLogger("dqaf_tui.watch.engine")
        for i in range(3):
            log.warning("line %d", i)
    finally:
        stop_logging()
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Logging error" not in err, err
    assert len(told) == 1 and "No space left on device" in told[0], told
