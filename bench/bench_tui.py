"""Key-press-to-screen latency of the operator TUI while the CPU is busy.

Opens the episode screen over a real store holding ``--episodes`` assessed episodes and
presses ``n`` (next episode) ``--presses`` times, timing each press from the key event
to the end of the first frame drawn with the next episode's detail on screen. Meanwhile
``--busy`` background threads burn CPU: ``--kind python`` (the worst case for the UI
thread: pure-Python work competes with it for the interpreter lock) or ``--kind numpy``
(array work that releases the lock; its BLAS runs on one thread, so each busy thread
takes one core) or ``--kind analysis`` (the engine's own work: sample episodes read and
assessed, one after another). Prints the median, 90th percentile and worst latency after one
warm-up press; the target is under 100 ms.

Presses are ``--gap`` seconds apart (default 0.1 s, a fast operator): each starts from
a settled screen, as an operator's does. Back to back (``--gap 0``) a press lands just
after the previous frame, so it also waits for the previous press's trailing work and
for Textual's next frame slot (at most 60 frames a second, and after a frame longer
than 1/60 s the update timer skips to the slot after next): up to 33 ms that are not
the cost of the press. ``--decided`` accepts every other episode first, so that each
step also changes which keys the footer shows enabled, as in a working session.
``--samples`` shows the shipped sample takes instead of made-up reports: each step
then also starts reading the take's per-step traces and both camera frames in thread
workers (they arrive after the timed frame, and compete with the next press).

    /work/venv/bin/python bench/bench_tui.py [--episodes 30] [--presses 40] [--busy 1]
                                             [--kind python|numpy|analysis]
                                             [--width 120 --height 40] [--gap 0.1] [--decided]
                                             [--samples]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from sample_assessments import sample_assessment
from tui_fakes import FakeEngine, StubSession, make_assessment

from dqaf_tui.app import DqafApp
from dqaf_tui.keymap import LoadedKeymap
from dqaf_tui.runtime import blas_threads, tui_runtime
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.store import Store

TARGET_MS = 100.0


def fill_store(state: Path, root: Path, n: int, decided: bool = False,
               samples: bool = False) -> list[str]:
    """``n`` assessed episodes, every other one accepted if ``decided``; returns their
    keys, newest first (the queue order). ``samples``: the assessments of the shipped
    sample episodes in turn (real recordings: the screen reads their per-step traces
    and camera frames in the background, as a station does), else made-up ones."""
    keys = [f"episode_{i:04d}" for i in range(1, n + 1)]
    names = [f"episode_{i:04d}" for i in range(1, 9)]
    with Store.open(state) as store:
        for i, key in enumerate(keys):
            store.upsert_episode(key, root / key, f"fp-{key}", "unitree_json",
                                 task="pick_can", state="complete")
            a = (sample_assessment(names[i % len(names)]) if samples else
                 make_assessment(key, score=2.0 + (i * 0.7) % 8, duration=10.0 + i % 40))
            store.add_assessment(key, a.model_dump(mode="json"), f"fp-{key}")
            if decided and i % 2:
                store.record_decision(key, "accept", "bench", task="pick_can")
    return keys[::-1]


def burn_python(stop: threading.Event) -> None:
    """Pure-Python arithmetic: holds the interpreter lock whenever it runs."""
    x = 0
    while not stop.is_set():
        for i in range(10_000):
            x = (x * 31 + i) % 1_000_003


def burn_numpy(stop: threading.Event) -> None:
    """Large array arithmetic: releases the interpreter lock inside each operation."""
    import numpy as np

    a = np.random.default_rng(0).random((600, 600))
    while not stop.is_set():
        a = np.sqrt(a @ a.T) / 600.0


def burn_analysis(stop: threading.Event) -> None:
    """What the watch engine does with a finished episode, over and over: read a
    recorder-format episode from disk and assess it with kinematic progress (the
    sample task and its references; the numeric work of ``watch``)."""
    from dqaf_tui.analysis.pipeline import assess
    from dqaf_tui.session import Session
    from dqaf_tui.sources.unitree_json import read_unitree_episode

    folder = Path(__file__).resolve().parent.parent / "sample_episodes" / "pick_can"
    session = Session()
    episodes = sorted(p for p in folder.glob("episode_*") if p.is_dir())
    task, source = session.task_for(episodes[0])
    backends = session.backends_for(task)
    while not stop.is_set():
        for path in episodes:
            if stop.is_set():
                return
            assess(read_unitree_episode(path), task, backends, session.context(source))


BURNERS = {"python": burn_python, "numpy": burn_numpy, "analysis": burn_analysis}


async def wait_until(condition: Any, timeout: float = 5.0) -> None:
    deadline = time.perf_counter() + timeout
    while not condition():
        if time.perf_counter() > deadline:
            raise TimeoutError("the screen did not update")
        await asyncio.sleep(0.0005)


class FirstFrame:
    """Resolves when the screen draws its first frame showing episode ``key``.

    Textual has no public hook for "a frame was drawn", so this wraps the screen's
    ``_compositor_refresh`` (the step that writes a frame to the terminal) and checks,
    as each frame starts, whether the screen's detail is already ``key``'s. Waiting
    instead for the detail to change and then for ``call_after_refresh`` loses the race
    whenever the frame follows the change before the waiting code runs again: it then
    times the frame after (tens of milliseconds later, if there is one at all).
    """

    def __init__(self, screen: EpisodeScreen) -> None:
        self._key: str | None = None
        self._drawn: asyncio.Future[float] | None = None
        draw = screen._compositor_refresh

        def timed_draw() -> None:
            detail = screen.detail
            showing = detail is not None and detail.row.key == self._key
            draw()
            if showing and self._drawn is not None and not self._drawn.done():
                self._drawn.set_result(time.perf_counter())

        screen._compositor_refresh = timed_draw  # type: ignore[method-assign]

    def expect(self, key: str) -> asyncio.Future[float]:
        """A future for the time of the first frame, from now, that shows ``key``."""
        self._key = key
        self._drawn = asyncio.get_running_loop().create_future()
        return self._drawn


async def measure(args: argparse.Namespace) -> list[float]:
    """Latency of each press (ms), over a store in a temporary folder removed after."""
    with tempfile.TemporaryDirectory(prefix="bench_tui_") as tmp:
        return await measure_in(args, Path(tmp))


async def measure_in(args: argparse.Namespace, tmp: Path) -> list[float]:
    root, state = tmp / "recordings", tmp / "state"
    order = fill_store(state, root, args.episodes, args.decided, args.samples)
    app = DqafApp(root, StubSession("bench"), "bench", state, auto_open=False,
                  engine_factory=FakeEngine, keys=LoadedKeymap())
    latencies: list[float] = []
    async with app.run_test(size=(args.width, args.height)) as pilot:
        await wait_until(lambda: len(app.model.rows) == args.episodes)
        app.open_episode(order[0])
        await wait_until(lambda: isinstance(app.screen, EpisodeScreen)
                         and app.screen.detail is not None)
        await app.workers.wait_for_complete()
        stop = threading.Event()
        burn = BURNERS[args.kind]
        burners = [threading.Thread(target=burn, args=(stop,), daemon=True)
                   for _ in range(args.busy)]
        for t in burners:
            t.start()
        try:
            screen = app.screen
            assert isinstance(screen, EpisodeScreen)
            frames = FirstFrame(screen)
            for i in range(1, args.presses + 1):
                expected = order[i % len(order)]
                if i % len(order) == 0:  # wrap around: back to the top of the queue
                    screen.show_key(expected)
                    await wait_until(lambda e=expected: screen.detail.row.key == e)
                    continue
                await asyncio.sleep(args.gap)
                drawn = frames.expect(expected)
                t0 = time.perf_counter()
                app.simulate_key("n")
                t1 = await asyncio.wait_for(drawn, timeout=5.0)
                latencies.append((t1 - t0) * 1000.0)
        finally:
            stop.set()
            for t in burners:
                t.join()
        await pilot.pause()
    return latencies


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--presses", type=int, default=40)
    parser.add_argument("--samples", action="store_true",
                        help="real sample takes (their traces and frames are read as the "
                             "operator steps) instead of made-up assessments")
    parser.add_argument("--busy", type=int, default=1, help="CPU-burning threads")
    parser.add_argument("--kind", choices=tuple(BURNERS), default="python",
                        help="what the busy threads run (python holds the interpreter lock)")
    parser.add_argument("--width", type=int, default=120)
    parser.add_argument("--height", type=int, default=40)
    parser.add_argument("--gap", type=float, default=0.1,
                        help="seconds between presses (0: back to back)")
    parser.add_argument("--decided", action="store_true",
                        help="every other episode already accepted: each step changes "
                             "which keys are enabled (undo), as in a working session")
    args = parser.parse_args()
    # As run_app runs the TUI (tui_runtime). One busy thread is one busy core: OpenBLAS
    # would run each matrix product of a numpy burner on every core (an explicit
    # setting in the environment wins).
    with blas_threads(1), tui_runtime():
        ms = sorted(asyncio.run(measure(args))[1:])  # the first press warms caches up
    p90 = ms[min(len(ms) - 1, int(0.9 * len(ms)))]
    verdict = "ok" if p90 < TARGET_MS else "SLOW"
    print(f"key 'n' -> next episode on screen, {len(ms)} presses, {args.busy} busy "
          f"{args.kind} thread(s), {args.width}x{args.height}, {args.gap:g} s apart"
          f"{', every other one decided' if args.decided else ''}: "
          f"median {statistics.median(ms):.1f} ms, "
          f"p90 {p90:.1f} ms, max {ms[-1]:.1f} ms (target < {TARGET_MS:.0f} ms: {verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
