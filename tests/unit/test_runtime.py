"""The runtime settings (``dqaf_tui.runtime``): each context manager gives back what it
found, nested or not, and the entry points leave the interpreter as it was."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dqaf_tui import runtime
from dqaf_tui.cli import main
from dqaf_tui.runtime import (
    BLAS_ENV,
    blas_threads,
    cli_runtime,
    freeze_heap,
    frozen_heap,
    switch_interval,
    tui_runtime,
)

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


@pytest.fixture
def unfrozen() -> None:
    """These tests freeze and unfreeze the heap themselves, from an unfrozen one. No
    code leaves it frozen outside a runtime block, so a frozen heap here is a leak."""
    assert gc.get_freeze_count() == 0, "something left the heap frozen"


@pytest.fixture
def no_blas_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for var in BLAS_ENV:
        monkeypatch.delenv(var, raising=False)


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


def test_switch_interval_is_set_inside_and_restored_after() -> None:
    before = sys.getswitchinterval()
    with switch_interval(0.002):
        assert sys.getswitchinterval() == pytest.approx(0.002)
        with switch_interval(0.003):
            assert sys.getswitchinterval() == pytest.approx(0.003)
        assert sys.getswitchinterval() == pytest.approx(0.002)
    assert sys.getswitchinterval() == before
    with pytest.raises(RuntimeError), switch_interval(0.002):
        raise RuntimeError
    assert sys.getswitchinterval() == before


def test_frozen_heap_unfreezes_what_it_froze(unfrozen: None) -> None:
    freeze_heap()
    assert gc.get_freeze_count() == 0, "outside a block: nothing"
    with frozen_heap():
        assert gc.get_freeze_count() == 0, "entering freezes nothing by itself"
        freeze_heap()
        frozen = gc.get_freeze_count()
        assert frozen > 0
        _later = [object() for _ in range(10)]
        freeze_heap()
        assert gc.get_freeze_count() <= frozen, "once per block"
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError), frozen_heap():
        freeze_heap()
        raise RuntimeError
    assert gc.get_freeze_count() == 0


def test_nested_frozen_heaps_each_restore_what_they_found(unfrozen: None) -> None:
    with frozen_heap():
        with frozen_heap():  # run_app's inside main's: the app freezes
            freeze_heap()
            assert gc.get_freeze_count() > 0
        assert gc.get_freeze_count() == 0, "the inner block found nothing frozen"
        freeze_heap()  # analyze's freeze in main's block
        frozen = gc.get_freeze_count()
        with frozen_heap():
            freeze_heap()
        assert 0 < gc.get_freeze_count() <= frozen, "the inner block found it frozen"
    assert gc.get_freeze_count() == 0


def test_a_freeze_made_elsewhere_is_left_alone(unfrozen: None) -> None:
    gc.freeze()
    try:
        frozen = gc.get_freeze_count()
        with frozen_heap():
            _more = [object() for _ in range(10)]
            freeze_heap()
            assert 0 < gc.get_freeze_count() <= frozen
        assert 0 < gc.get_freeze_count() <= frozen, "not unfrozen"
    finally:
        gc.unfreeze()


def test_a_heap_frozen_before_the_process_exits_stays_frozen(unfrozen: None) -> None:
    """``exiting`` (the ``dqaf-tui`` program): unfreezing would only slow the exit."""
    try:
        with frozen_heap(exiting=True):
            freeze_heap()
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()


def test_blas_env_is_set_inside_and_removed_after(no_blas_env: None) -> None:
    with blas_threads(1):
        assert all(os.environ[var] == "1" for var in BLAS_ENV)
    assert not any(var in os.environ for var in BLAS_ENV)


def test_a_blas_setting_of_the_user_wins(monkeypatch: pytest.MonkeyPatch,
                                         no_blas_env: None) -> None:
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    before = _blas_threads()
    with blas_threads(1):
        assert os.environ["OPENBLAS_NUM_THREADS"] == "2"
        assert os.environ["OMP_NUM_THREADS"] == "1"
        assert _blas_threads() == before, "threadpoolctl leaves the loaded BLAS alone"
    assert os.environ["OPENBLAS_NUM_THREADS"] == "2"
    assert "OMP_NUM_THREADS" not in os.environ


def test_blas_loaded_already_is_limited_inside_and_restored_after(no_blas_env: None) -> None:
    import numpy  # noqa: F401  (loaded before the block, as under pytest)

    before = _blas_threads()
    assert before, "numpy's BLAS is visible to threadpoolctl"
    with blas_threads(1):
        assert _blas_threads() == [1] * len(before)
    assert _blas_threads() == before


def test_blas_loaded_inside_the_block_reads_the_limit() -> None:
    """Before numpy is imported (``cli.main``), the environment does it."""
    code = ("import os\n"
            "from dqaf_tui.runtime import BLAS_ENV, blas_threads\n"
            "with blas_threads(1):\n"
            "    import numpy\n"
            "    from threadpoolctl import threadpool_info\n"
            "    n = {i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'}\n"
            "print(sorted(n), [v for v in BLAS_ENV if v in os.environ])\n")
    env = {k: v for k, v in os.environ.items() if k not in BLAS_ENV}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)
    assert out.stdout.strip() == "[1] []"


def test_entry_runtimes_restore_everything(unfrozen: None, no_blas_env: None) -> None:
    interval = sys.getswitchinterval()
    with tui_runtime():
        assert sys.getswitchinterval() == pytest.approx(runtime.UI_SWITCH_INTERVAL_S)
        freeze_heap()
        assert gc.get_freeze_count() > 0
    with cli_runtime():
        assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
        freeze_heap()
        assert gc.get_freeze_count() > 0
    assert sys.getswitchinterval() == interval
    assert gc.get_freeze_count() == 0
    assert not any(var in os.environ for var in BLAS_ENV)


def test_analyze_in_process_leaves_the_interpreter_as_it_was(
        unfrozen: None, no_blas_env: None, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``analyze`` freezes the heap once its episodes are found (inside ``main``)."""
    calls: list[int] = []

    def counted() -> None:
        freeze_heap()
        calls.append(gc.get_freeze_count())

    interval = sys.getswitchinterval()
    monkeypatch.setattr(runtime, "freeze_heap", counted)
    code = main(["analyze", str(SAMPLE / "episode_0001"), "--json", "--no-vlm", "--jobs", "1"])
    assert code == 0 and capsys.readouterr().out.count("\n") == 1
    assert calls and calls[0] > 0, "frozen while it ran"
    assert gc.get_freeze_count() == 0
    assert sys.getswitchinterval() == interval
    assert not any(var in os.environ for var in BLAS_ENV)


SWALLOWED = """
import os, signal, sys, weakref
from dqaf_tui import runtime
runtime.remember_interrupts()

class Module:
    pass

def dropped(_):  # as the import system's lock callbacks: Python can only report it
    os.kill(os.getpid(), signal.SIGINT)
    for _ in range(3):
        pass

m = Module()
ref = weakref.ref(m, dropped)
del m
print("went on", flush=True)
try:
    runtime.check_interrupt()
except KeyboardInterrupt:
    sys.exit(130)
"""


def test_an_interrupt_python_could_only_report_is_neither_printed_nor_lost() -> None:
    """SIGINT raised inside a weakref callback (where an interrupt at start-up lands
    while modules load) is an unraisable exception: without ``remember_interrupts``
    Python prints its traceback and goes on as if nothing happened."""
    proc = subprocess.run([sys.executable, "-c", SWALLOWED], capture_output=True,
                          text=True, timeout=60)
    assert proc.stdout == "went on\n"
    assert "Traceback" not in proc.stderr and "Exception ignored" not in proc.stderr
    assert proc.returncode == 130
    plain = subprocess.run([sys.executable, "-c", SWALLOWED.replace(
        "runtime.remember_interrupts()", "")], capture_output=True, text=True, timeout=60)
    assert "Exception ignored" in plain.stderr and plain.returncode == 0  # lost


def test_other_unraisable_exceptions_are_still_reported() -> None:
    code = ("import weakref\nfrom dqaf_tui import runtime\nruntime.remember_interrupts()\n"
            "class M: pass\nm = M()\ndef cb(_): raise ValueError('in a callback')\n"
            "r = weakref.ref(m, cb)\ndel m\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60)
    assert "ValueError: in a callback" in proc.stderr and proc.returncode == 0
