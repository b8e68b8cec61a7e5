"""Key-press-to-screen latency of the operator TUI while the CPU is busy.

Opens the episode screen over a real store holding ``--episodes`` assessed episodes and
presses ``n`` (next episode) ``--presses`` times, timing each press from the key event
to the first screen refresh after the next episode's detail is on screen. Meanwhile
``--busy`` background threads burn CPU: ``--kind python`` (the worst case for the UI
thread: pure-Python work competes with it for the interpreter lock) or ``--kind numpy``
(array work that releases the lock). Prints the median, 90th percentile and worst
latency after one warm-up press; the target is under 100 ms.

    /work/venv/bin/python bench/bench_tui.py [--episodes 30] [--presses 40] [--busy 1]
                                             [--kind python|numpy] [--width 120 --height 40]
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

from test_tui_fakes import FakeEngine, StubSession, make_assessment

from dqaf_tui.app import DqafApp
from dqaf_tui.keymap import LoadedKeymap
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.store import Store

TARGET_MS = 100.0


def fill_store(state: Path, root: Path, n: int) -> list[str]:
    """``n`` assessed episodes; returns their keys, newest first (the queue order)."""
    keys = [f"episode_{i:04d}" for i in range(1, n + 1)]
    with Store.open(state) as store:
        for i, key in enumerate(keys):
            store.upsert_episode(key, root / key, f"fp-{key}", "unitree_json",
                                 task="pick_can", state="complete")
            a = make_assessment(key, score=2.0 + (i * 0.7) % 8, duration=10.0 + i % 40)
            store.add_assessment(key, a.model_dump(mode="json"), f"fp-{key}")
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


async def wait_until(condition: Any, timeout: float = 5.0) -> None:
    deadline = time.perf_counter() + timeout
    while not condition():
        if time.perf_counter() > deadline:
            raise TimeoutError("the screen did not update")
        await asyncio.sleep(0.0005)


async def after_refresh(screen: EpisodeScreen) -> None:
    done = asyncio.get_running_loop().create_future()
    screen.call_after_refresh(lambda: done.done() or done.set_result(None))
    await done


async def measure(args: argparse.Namespace) -> list[float]:
    tmp = Path(tempfile.mkdtemp(prefix="bench_tui_"))
    root, state = tmp / "recordings", tmp / "state"
    order = fill_store(state, root, args.episodes)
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
        burn = burn_numpy if args.kind == "numpy" else burn_python
        burners = [threading.Thread(target=burn, args=(stop,), daemon=True)
                   for _ in range(args.busy)]
        for t in burners:
            t.start()
        try:
            screen = app.screen
            assert isinstance(screen, EpisodeScreen)
            for i in range(1, args.presses + 1):
                expected = order[i % len(order)]
                if i % len(order) == 0:  # wrap around: back to the top of the queue
                    screen.show_key(expected)
                    await wait_until(lambda e=expected: screen.detail.row.key == e)
                    continue
                t0 = time.perf_counter()
                app.simulate_key("n")
                await wait_until(lambda e=expected: screen.detail is not None
                                 and screen.detail.row.key == e)
                await after_refresh(screen)
                latencies.append((time.perf_counter() - t0) * 1000.0)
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
    parser.add_argument("--busy", type=int, default=1, help="CPU-burning threads")
    parser.add_argument("--kind", choices=("python", "numpy"), default="python",
                        help="what the busy threads run (python holds the interpreter lock)")
    parser.add_argument("--width", type=int, default=120)
    parser.add_argument("--height", type=int, default=40)
    args = parser.parse_args()
    ms = sorted(asyncio.run(measure(args))[1:])  # the first press warms caches up
    p90 = ms[min(len(ms) - 1, int(0.9 * len(ms)))]
    verdict = "ok" if p90 < TARGET_MS else "SLOW"
    print(f"key 'n' -> next episode on screen, {len(ms)} presses, {args.busy} busy "
          f"{args.kind} thread(s), {args.width}x{args.height}: "
          f"median {statistics.median(ms):.1f} ms, "
          f"p90 {p90:.1f} ms, max {ms[-1]:.1f} ms (target < {TARGET_MS:.0f} ms: {verdict})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
