"""The collector's start-up pause (``runtime.start_up_pause``): off while a command
starts up, on again when it runs, or, for ``analyze``, when it freezes its heap; never
left off, and a collector the caller turned off stays off."""

from __future__ import annotations

import argparse
import gc
from collections.abc import Iterator
from pathlib import Path

import pytest

from dqaf_tui import runtime
from dqaf_tui.cli import main
from dqaf_tui.runtime import end_start_up, freeze_heap, frozen_heap, start_up_pause

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


@pytest.fixture(autouse=True)
def collector_on() -> Iterator[None]:
    assert gc.isenabled() and gc.get_freeze_count() == 0
    yield
    assert gc.get_freeze_count() == 0
    if not gc.isenabled():
        gc.enable()
        pytest.fail("the collector was left off")


def test_paused_inside_on_again_after_even_on_error() -> None:
    with start_up_pause():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(KeyError), start_up_pause():
        raise KeyError
    assert gc.isenabled()


def test_end_start_up_and_a_freeze_end_the_pause_early() -> None:
    with start_up_pause():
        end_start_up()
        assert gc.isenabled()
        end_start_up()  # once only
    assert gc.isenabled()
    with frozen_heap(), start_up_pause():
        assert not gc.isenabled()
        freeze_heap()
        assert gc.isenabled() and gc.get_freeze_count() > 0
    end_start_up()  # outside any pause: nothing
    assert gc.isenabled()


def test_a_freeze_outside_a_runtime_block_leaves_the_pause_alone() -> None:
    with start_up_pause():
        freeze_heap()  # a library caller's: no frozen_heap block, so nothing
        assert not gc.isenabled() and gc.get_freeze_count() == 0
    assert gc.isenabled()


def test_a_collector_turned_off_by_the_caller_stays_off() -> None:
    gc.disable()
    try:
        with start_up_pause():
            assert not gc.isenabled()
            end_start_up()
            assert not gc.isenabled()
        assert not gc.isenabled()
        with frozen_heap(), start_up_pause():
            freeze_heap()
            assert not gc.isenabled()
    finally:
        gc.enable()


def test_a_pause_inside_a_pause_leaves_it_to_the_outer_one() -> None:
    with start_up_pause():
        with start_up_pause():
            pass
        assert not gc.isenabled()
    assert gc.isenabled()


def test_analyze_runs_paused_until_it_freezes(monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    seen: list[tuple[bool, bool]] = []
    real = runtime.freeze_heap

    def watched() -> None:
        before = gc.isenabled()
        real()
        seen.append((before, gc.isenabled()))

    monkeypatch.setattr(runtime, "freeze_heap", watched)
    code = main(["analyze", str(SAMPLE / "episode_0001"), "--json", "--no-vlm", "--jobs", "1"])
    assert code == 0 and capsys.readouterr().out.count("\n") == 1
    assert seen == [(False, True)]


def test_a_command_that_freezes_nothing_runs_with_the_collector_on(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import dqaf_tui.commands.validate as validate

    seen: list[bool] = []

    def run(args: argparse.Namespace) -> int:
        seen.append(gc.isenabled())
        return 0

    monkeypatch.setattr(validate, "run", run)
    assert main(["validate", str(SAMPLE), "--labels", str(SAMPLE / "labels.csv")]) == 0
    assert seen == [True]


def test_a_usage_error_leaves_the_collector_on(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["analyze", "--jobs", "x", str(SAMPLE)])
    assert "expected a whole number" in capsys.readouterr().err
