"""The interpreter settings a run changes, each a context manager that restores them.

Only the entry points enter them: :func:`cli_runtime` wraps every command
(``cli.main``), :func:`tui_runtime` the operator TUI (``app.run_app``). Code below them
changes none of these settings; it may only say when the heap of a run is built
(:func:`freeze_heap`), which does nothing outside such a block (a library caller's
garbage collector is left as it is).

- **BLAS threads** (:func:`blas_threads`): the analysis works on small arrays, so a
  pool of BLAS threads spinning on every core gains nothing there and takes the CPU
  from the operator's screen and from the worker processes of ``analyze``.
- **Thread switch interval** (:func:`switch_interval`): the engine's threads share
  the interpreter with the TUI's event loop; 1 ms (the default is 5 ms) lets a key
  press reach the screen sooner while an analysis runs (``bench/bench_tui.py``:
  median 126 -> 86 ms with a busy thread).
- **Frozen heap** (:func:`frozen_heap`, :func:`freeze_heap`): what a run builds at
  start-up (modules, the task, the episode handles; the TUI's widgets and rows) lives
  as long as the run. Frozen, the cyclic collector's full passes no longer walk it
  with the interpreter lock held (on the TUI, a 50-100 ms stall of the screen every
  few dozen key presses; 20-30 ms without it), and forked workers do not write to the
  pages that hold it, which stay shared.
- **Start-up pause** (:func:`start_up_pause`): while a command starts up (its modules
  imported, its parser built) almost every object made lives until its end, so the
  collector's passes then find nothing to free. A command that freezes its heap once
  built (``analyze``) keeps the collector paused until it does; any other, until it
  runs. ``analyze`` over 100 episodes: 99 young and 9 middle collections, 18 ms, down
  to 27 and 2, 5 ms (the few cycles made meanwhile stay, frozen: not measurable in the
  peak memory).
- **Fast exit** (:func:`exit_process`): after a command that allows it (``analyze``)
  the ``dqaf-tui`` program runs the exit handlers and ends without tearing the
  interpreter down; freeing every module and object of a run takes 20-25 ms (100
  episodes) and writes nothing.
"""

from __future__ import annotations

import atexit
import gc
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from typing import NoReturn

#: The variables OpenBLAS, OpenMP and MKL read, once, when they are loaded.
BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: The TUI's thread switch interval, in seconds (module docstring).
UI_SWITCH_INTERVAL_S = 0.001

#: How many :func:`frozen_heap` blocks are open (entered by the entry points' thread).
_open_blocks = 0
#: Whether :func:`start_up_pause` paused the collector and it is not on again yet.
_paused = False
#: Whether the command run may end the process at once (:func:`exit_process`).
_fast_exit = False
#: Whether SIGINT came since :func:`remember_interrupts` (:func:`interrupted`).
_interrupted = False


@contextmanager
def blas_threads(limit: int = 1) -> Iterator[None]:
    """BLAS on at most ``limit`` threads inside the block; what the user set in the
    environment wins.

    For the libraries loaded inside the block, through the environment
    (:data:`BLAS_ENV`, read once when a library loads): each variable not set is set,
    and removed on leaving. For those loaded already (numpy imported before the
    block), through threadpoolctl when the user set none of the variables: it limits
    them and gives them their own limits back on leaving."""
    added = [var for var in BLAS_ENV if var not in os.environ]
    for var in added:
        os.environ[var] = str(limit)
    limiter: AbstractContextManager[object] = nullcontext()
    # Without numpy nothing is loaded yet: no need to import threadpoolctl and scan the
    # process's libraries (``cli.main`` enters this before anything imports numpy).
    if "numpy" in sys.modules and len(added) == len(BLAS_ENV):
        from threadpoolctl import threadpool_limits

        limiter = threadpool_limits(limits=limit)
    try:
        with limiter:
            yield
    finally:
        for var in added:
            os.environ.pop(var, None)


@contextmanager
def switch_interval(seconds: float) -> Iterator[None]:
    """``sys.setswitchinterval(seconds)`` inside the block, the previous interval after."""
    previous = sys.getswitchinterval()
    sys.setswitchinterval(seconds)
    try:
        yield
    finally:
        sys.setswitchinterval(previous)


@contextmanager
def frozen_heap(*, exiting: bool = False) -> Iterator[None]:
    """A block in which :func:`freeze_heap` may freeze the heap; on leaving it, the heap
    is unfrozen if it was not frozen on entering.

    So nested blocks restore what each found, and a heap frozen by code outside these
    blocks stays as it was: the block freezes nothing more (the collector cannot give
    back only part of its permanent generation). ``exiting``: the process ends with
    the block (the ``dqaf-tui`` program), so the heap stays frozen: unfreezing it would
    only make the interpreter's last collections walk all of it (35 ms at the end of
    ``analyze`` over 100 episodes)."""
    global _open_blocks
    was_frozen = gc.get_freeze_count() > 0
    _open_blocks += 1
    try:
        yield
    finally:
        _open_blocks -= 1
        if not (was_frozen or exiting) and gc.get_freeze_count() > 0:
            gc.unfreeze()


def freeze_heap() -> None:
    """Inside a :func:`frozen_heap` block, move every object alive now into the
    collector's permanent generation, until the block ends: once, when what lives as
    long as the run is built (module docstring); that ends a :func:`start_up_pause`.
    Outside such a block nothing, and inside it nothing more when the heap is frozen
    already."""
    if _open_blocks and gc.get_freeze_count() == 0:
        gc.freeze()
    if _open_blocks:
        end_start_up()


@contextmanager
def start_up_pause() -> Iterator[None]:
    """A command's start-up (module docstring): the cyclic collector off from the start
    of the block until :func:`end_start_up` or :func:`freeze_heap` (inside a
    :func:`frozen_heap` block) is called, or the block ends; then on again, if it was on
    when the block was entered (a collector a caller turned off stays off)."""
    global _paused
    if not gc.isenabled():  # off already (by a caller, or by an enclosing pause)
        yield
        return
    gc.disable()
    _paused = True
    try:
        yield
    finally:
        end_start_up()


def end_start_up() -> None:
    """The start-up is over: the collector :func:`start_up_pause` paused is on again
    (nothing if none is paused)."""
    global _paused
    if _paused:
        _paused = False
        gc.enable()


@contextmanager
def cli_runtime(*, exiting: bool = False) -> Iterator[None]:
    """What every command runs in (``cli.main``): BLAS on one thread, and a heap that
    the command may freeze once it has built what lives until its end (``exiting``:
    see :func:`frozen_heap`)."""
    with blas_threads(1), frozen_heap(exiting=exiting):
        yield


@contextmanager
def tui_runtime() -> Iterator[None]:
    """What the operator TUI runs in (``app.run_app``): the UI's switch interval, and a
    heap the app freezes once the engine has started."""
    with switch_interval(UI_SWITCH_INTERVAL_S), frozen_heap():
        yield


def allow_fast_exit() -> None:
    """The command that runs writes nothing that the interpreter's teardown would
    finish (its files closed, its threads joined): :func:`exit_process` may skip it."""
    global _fast_exit
    _fast_exit = True


def exit_process(status: int) -> NoReturn:
    """End the process (the ``dqaf-tui`` program) with ``status``. After a command that
    :func:`allow_fast_exit` and with no other thread running: the standard streams
    flushed, the exit handlers run (``atexit``: logging's, Ray's, ...), then
    ``os._exit``, without the teardown (module docstring). Otherwise, or when a stream
    cannot be flushed, ``sys.exit``: the interpreter's own exit, which reports it."""
    if _fast_exit and threading.active_count() == 1:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (OSError, ValueError):
            sys.exit(status)
        atexit._run_exitfuncs()
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except (OSError, ValueError):
            sys.exit(status)
        os._exit(status)
    sys.exit(status)


def _on_interrupt(signum: int, frame: object) -> None:
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def _on_unraisable(u: sys.UnraisableHookArgs) -> None:
    global _interrupted
    if u.exc_type is KeyboardInterrupt:
        _interrupted = True  # said by the program's one line, not as a traceback
        return
    sys.__unraisablehook__(u)


def remember_interrupts() -> None:
    """SIGINT raises ``KeyboardInterrupt`` as Python's own handler does, and is
    remembered (:func:`interrupted`). An interrupt that lands where Python can only
    report it ("Exception ignored in" and a traceback: a weakref callback of the
    import system, while a command's modules load) is then neither printed nor lost:
    the command asks :func:`check_interrupt` before it settles in. Other unraisable
    exceptions are reported as before. For the ``dqaf-tui`` program only
    (``cli.program``): it changes the process's handlers."""
    signal.signal(signal.SIGINT, _on_interrupt)
    sys.unraisablehook = _on_unraisable


def interrupted() -> bool:
    """Whether SIGINT came since :func:`remember_interrupts` (never without it)."""
    return _interrupted


def check_interrupt() -> None:
    """Raise ``KeyboardInterrupt`` when an interrupt came and was swallowed
    (:func:`remember_interrupts`): the program ends as an interrupted one does."""
    if _interrupted:
        raise KeyboardInterrupt
