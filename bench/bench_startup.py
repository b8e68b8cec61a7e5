"""Watcher start-up on a large recordings folder that is already assessed.

    python bench/bench_startup.py [--episodes 1000] [--frames 30]

Writes ``--episodes`` small recorder folders (``simulate.recorder.RecorderWriter``:
``--frames`` frames each, no images, byte for byte the recorder's layout) into a task
folder made by ``simulate()`` (its ``task.toml`` and expert reference), then:

1. first start: the engine (``watch.engine.Engine``, embedded backends) finds and
   assesses every episode; printed: episodes assessed per second;
2. second start, with the store of the first: the seconds from ``Engine.start()``
   until the engine is idle, every episode fingerprinted and found unchanged, nothing
   analyzed again (target: a few seconds).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import threading
import time
from pathlib import Path

from dqaf_tui.events import Assessed, Discovered, Event
from dqaf_tui.session import Session
from dqaf_tui.simulate import simulate
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.watch.engine import Engine

TASK = "pick can"


def write_episodes(task_dir: Path, n: int, frames: int) -> None:
    """``n`` short recordings, each a different slow arm motion."""
    for k in range(n):
        w = RecorderWriter(task_dir / f"episode_{k + 1:04d}", fps=30.0)
        w.create()
        for i in range(frames):
            a = 0.3 * math.sin(0.05 * i + 0.01 * k)
            arm = [0.1 + a, 0.2, 0.0, 0.5 - a, 0.0, 0.1 * a, 0.0]
            q = {"left_arm": arm, "right_arm": [-x for x in arm],
                 "left_ee": [1.0] * 6, "right_ee": [1.0 - 0.01 * i] * 6}
            w.add(q, q)
        w.finish()


class Counter:
    """Counts the engine's events by kind (from its threads)."""

    def __init__(self) -> None:
        self.counts: dict[type, int] = {}
        self.lock = threading.Lock()

    def __call__(self, e: Event) -> None:
        with self.lock:
            self.counts[type(e)] = self.counts.get(type(e), 0) + 1

    def __getitem__(self, kind: type) -> int:
        with self.lock:
            return self.counts.get(kind, 0)


def start_until_idle(root: Path, state: Path, timeout: float, linger: float = 0.0,
                     ) -> tuple[float, float, Counter]:
    """Start an engine, wait until idle (then ``linger`` s more, in case anything
    starts late); returns (start() seconds, seconds to idle, events)."""
    events = Counter()
    engine = Engine(root, Session(), state_dir=state, on_event=events)
    t0 = time.perf_counter()
    engine.start()
    t_started = time.perf_counter() - t0
    try:
        while not engine.idle():
            if time.perf_counter() - t0 > timeout:
                raise TimeoutError(f"not idle after {timeout:g} s")
            time.sleep(0.02)
        t_idle = time.perf_counter() - t0
        time.sleep(linger)
    finally:
        engine.stop()
    return t_started, t_idle, events


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=30)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        root, state = tmp / "recordings", tmp / "state"
        task_dir = root / TASK
        simulate(task_dir, n_good=0, n_bad=0, n_experts=1, seed=5, images=False)
        t0 = time.perf_counter()
        write_episodes(task_dir, a.episodes, a.frames)
        n = a.episodes + 1  # and the expert demo
        print(f"{a.episodes} episodes of {a.frames} frames (+1 expert demo) written in "
              f"{time.perf_counter() - t0:.1f} s")

        started, idle, ev = start_until_idle(root, state, timeout=3600)
        print(f"first start:  {ev[Assessed]} episodes assessed in {idle:.1f} s = "
              f"{ev[Assessed] / idle:.1f} episodes/s (start() {started:.2f} s)")
        if ev[Assessed] != n:
            print(f"  expected {n} assessments")
            return 1

        started, idle, ev = start_until_idle(root, state, timeout=600, linger=1.0)
        print(f"second start: idle {idle:.2f} s after start() with {ev[Discovered]} episodes "
              f"found and {ev[Assessed]} analyzed again (start() {started:.2f} s; "
              f"target: seconds)")
        if ev[Assessed] or ev[Discovered] != n:
            return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
