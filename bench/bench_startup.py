"""Start-up: what the program imports and how long it takes to start, and the watcher's
start-up on a large recordings folder that is already assessed.

    python bench/bench_startup.py [--runs 5] [--against REV] [--only imports|watch]
                                  [--episodes 1000] [--frames 30]

**Imports** (``--only imports``): for ``dqaf-tui --version``, ``analyze`` of one raw
episode (``sample_episodes/pick_can/episode_0001``) and ``analyze`` of one LeRobot
episode without and with a video (episodes 0 and 1 of ``../shared/data/
g1_inspire_pick_bottle``, when present), all ``--json --no-vlm``:

- the wall time of the whole process (best of ``--runs``, after a warm-up run; with
  compiled modules cached, as an installed program has them);
- ``python -X importtime`` (the quietest of 3 runs): the total import time and the
  heaviest top-level packages (the sum of their modules' own import times), in ms.

With ``--against REV`` the same figures for the package as it was at git revision
``REV`` (its tree exported to a temporary folder and put first on ``PYTHONPATH``),
printed beside today's: before and after.

**Watcher** (``--only watch``): writes ``--episodes`` small recorder folders
(``simulate.recorder.RecorderWriter``: ``--frames`` frames each, no images, byte for
byte the recorder's layout) into a task folder made by ``simulate()`` (its
``task.toml`` and expert reference), then:

1. first start: the engine (``watch.engine.Engine``, embedded backends) finds and
   assesses every episode; printed: episodes assessed per second;
2. second start, with the store of the first: the seconds from ``Engine.start()``
   until the engine is idle, every episode fingerprinted and found unchanged, nothing
   analyzed again (target: a few seconds).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from dqaf_tui.events import Assessed, Discovered, Event
from dqaf_tui.session import Session
from dqaf_tui.simulate import simulate
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.watch.engine import Engine

TASK = "pick can"
ROOT = Path(__file__).resolve().parents[1]
RAW_EPISODE = ROOT / "sample_episodes" / "pick_can" / "episode_0001"
REAL_DATA = ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle"


def command_lines() -> list[tuple[str, list[str]]]:
    """The measured command lines: (label, argv after ``dqaf-tui``)."""
    out = [("--version", ["--version"]),
           ("analyze 1 raw episode", ["analyze", str(RAW_EPISODE), "--json", "--no-vlm"])]
    if (REAL_DATA / "meta" / "info.json").is_file():
        for index, what in (("0", "no video"), ("1", "video")):
            out.append((f"analyze 1 LeRobot episode ({what})",
                        ["analyze", str(REAL_DATA), "--episodes", index, "--json",
                         "--no-vlm"]))
    return out


#: Where the measured runs start: not the project folder, which ``python -m`` would put
#: first on ``sys.path`` (ahead of ``PYTHONPATH``).
NEUTRAL_CWD = Path(tempfile.gettempdir())


def run_env(tree: Path | None) -> dict[str, str]:
    """The environment of a measured run: the package of ``tree`` first when given."""
    env = dict(os.environ)
    # compiled modules cached, as an installed program has them
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if tree is not None:
        env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def wall_time(argv: list[str], env: dict[str, str], runs: int) -> float:
    """Best wall seconds of ``runs`` runs of ``python -m dqaf_tui ARGV`` (output
    discarded): the program's own cost, whatever else the machine is doing."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "dqaf_tui", *argv], env=env, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=NEUTRAL_CWD)
        times.append(time.perf_counter() - t0)
    return min(times)


def import_times(argv: list[str], env: dict[str, str]) -> tuple[float, dict[str, float]]:
    """``-X importtime`` of one run: total ms, and ms per top-level package (the sum of
    its modules' own times)."""
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "dqaf_tui", *argv],
                       env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                       check=True, cwd=NEUTRAL_CWD)
    per: dict[str, float] = defaultdict(float)
    for line in p.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        own, _, name = line.removeprefix("import time:").split("|")
        per[name.strip().split(".")[0]] += int(own) / 1000.0
    return sum(per.values()), dict(per)


def export_tree(rev: str, dst: Path) -> Path:
    """The project's tree at ``rev``, exported to ``dst`` (``git archive``)."""
    dst.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dst)], input=archive, check=True)
    return dst


def bench_imports(runs: int, against: str | None) -> None:
    """The import figures (module docstring), today's and, with ``against``, before."""
    with tempfile.TemporaryDirectory() as tmp:
        trees: list[tuple[str, Path | None]] = []
        if against:
            trees.append((against, export_tree(against, Path(tmp) / "before")))
        trees.append(("now", None))
        for label, argv in command_lines():
            print(f"{label}:")
            for name, tree in trees:
                env = run_env(tree)
                import_times(argv, env)  # compiles the tree's modules once
                wall = wall_time(argv, env, runs)
                # the quietest of 3 (the machine may be busy with other work)
                total, per = min((import_times(argv, env) for _ in range(3)),
                                 key=lambda r: r[0])
                top = sorted(per.items(), key=lambda kv: -kv[1])[:7]
                print(f"  {name:>8}: {wall:5.2f} s wall (best), imports {total:4.0f} ms "
                      f"({', '.join(f'{k} {v:.0f}' for k, v in top)})")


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


def bench_watch(episodes: int, frames: int) -> int:
    """The watcher's two starts (module docstring); 1 when the counts are wrong."""
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        root, state = tmp / "recordings", tmp / "state"
        task_dir = root / TASK
        simulate(task_dir, n_good=0, n_bad=0, n_experts=1, seed=5, images=False)
        t0 = time.perf_counter()
        write_episodes(task_dir, episodes, frames)
        n = episodes + 1  # and the expert demo
        print(f"{episodes} episodes of {frames} frames (+1 expert demo) written in "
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--against", metavar="REV", help="also measure the package at REV")
    ap.add_argument("--only", choices=("imports", "watch"))
    a = ap.parse_args(argv)
    if a.only != "watch":
        bench_imports(a.runs, a.against)
    if a.only != "imports":
        return bench_watch(a.episodes, a.frames)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
