"""Time of the assessment engine, from one episode's numbers to ``dqaf-tui analyze DIR``.

1. Analysis of one 15 s, 30 Hz, 26-dim G1 Inspire episode: metrics + segment
   statuses and R3 runs + subscores and score (target: under 5 ms).
2. The full ``assess`` of that episode with the kinematic progress backend (the expert
   reference aligned), evidence and template feedback (target: under 50 ms).
3. The 12 real G1 episodes beside the project (``../shared/data/g1_inspire_pick_bottle``,
   skipped when absent) through the LeRobot reader: read, assess, episodes per second.
4. ``dqaf-tui analyze DIR --json --no-vlm`` as a subprocess over 100 simulated 15 s
   episodes without images and their task.toml (target: under 2 s wall time in a single
   process including start-up), with ``--jobs 1`` and with the default worker
   processes (the same output), the start-up alone, and an in-process breakdown by
   stage. Runs as an installed program does: with its compiled modules cached.

Run: ``python bench/bench_analyze.py [--repeat 50] [--runs 3] [--keep DIR]``
(``--keep``: write the 100 episodes there once and reuse them on later runs).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.analysis.pipeline import Backends, assess
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.analysis.score import DEFAULT_WEIGHTS, metric_subscore, weighted_score
from dqaf_tui.analysis.segments import runs, statuses
from dqaf_tui.analysis.telemetry import measure
from dqaf_tui.analysis.thresholds import resolve
from dqaf_tui.batch import CHUNK, available_cpus, default_jobs
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.runtime import freeze_heap, frozen_heap
from dqaf_tui.simulate import EpisodeSpec, simulate, simulate_episode
from dqaf_tui.simulate.motion import PLAN
from dqaf_tui.simulate.taskfile import reference_frames
from dqaf_tui.task import Reference, ReferenceFrame, Task

ROOT = Path(__file__).resolve().parent.parent
REAL_DATA = ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle"
CLI = Path(sys.executable).with_name("dqaf-tui")
N_EPISODES = 100


def _sim(seed: int, skill: str) -> tuple[Episode, list[ReferenceFrame]]:
    sim = simulate_episode(EpisodeSpec(seed=seed, images=False, skill=skill,  # type: ignore[arg-type]
                                       duration=15.0))
    n = min(sim.n_frames, 450) if skill == "operator" else sim.n_frames
    ep = Episode(f"sim{seed}", Path(f"sim{seed}"), SourceFormat.UNITREE_JSON, sim.robot,
                 sim.spec.fps, sim.t[:n], sim.state[:n], sim.command[:n])
    return ep, [ReferenceFrame(t=f.t, subtask=f.subtask, caption=f.caption)
                for f in reference_frames(sim)]


def analysis(ep: Episode, task: Task) -> float:
    """Metrics, per-segment statuses and runs, subscores and the score."""
    meas = measure(ep, task.analysis.segment_seconds)
    th = resolve(task)
    subs = {}
    for name in METRICS:
        lv = th.get("segment", name)
        vals = meas.segment_values(name)
        runs(name, vals, statuses(vals, lv.theta), lv.theta, lv.spread)
        subs[name] = metric_subscore(meas.episode_values[name], vals,
                                     th.get("episode", name), lv)
    return weighted_score(subs, DEFAULT_WEIGHTS)


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Best and median wall time of ``fn`` in ms over ``repeat`` calls (after 3 warm-ups)."""
    for _ in range(3):
        fn()
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1000.0)
    return min(out), statistics.median(out)


def verdict(value: float, target: float) -> str:
    return f"{'ok' if value < target else 'MISSES'} (target < {target:g})"


def bench_one(repeat: int) -> None:
    ep, _ = _sim(7, "operator")
    ref, frames = _sim(8, "expert")
    task = Task(name="pick_can", robot="g1_inspire", plan=list(PLAN),
                reference=Reference(frames=frames))
    print(f"1-2. one episode: {ep.duration:.1f} s, {ep.n_frames} frames, {ep.robot.dim} dims, "
          f"{ep.fps:g} Hz")
    best, med = timed(lambda: analysis(ep, task), repeat)
    print(f"  metrics + segments + score     best {best:6.2f} ms  median {med:6.2f} ms  "
          f"{verdict(med, 5.0)}")
    best, med = timed(lambda: assess(ep, Task(name="t", robot="g1_inspire")), repeat)
    print(f"  assess, telemetry only         best {best:6.2f} ms  median {med:6.2f} ms")
    backends = Backends(semantic=KinematicProgress([ref], task))
    best, med = timed(lambda: assess(ep, task, backends), repeat)
    a = assess(ep, task, backends)
    print(f"  assess with kinematic progress best {best:6.2f} ms  median {med:6.2f} ms  "
          f"{verdict(med, 50.0)}")
    print(f"    stages (ms): {a.provenance.timings_ms}")


def bench_real() -> None:
    if not REAL_DATA.is_dir():
        print(f"3. real episodes: skipped ({REAL_DATA} not found)")
        return
    from dqaf_tui.sources.lerobot import LeRobotDataset

    task = Task(name="pick_bottle", robot="g1_inspire")
    t0 = time.perf_counter()
    handles = list(LeRobotDataset(REAL_DATA, robot_hint="g1_inspire"))
    reads, t_assess, frames = [], 0.0, 0
    for h in handles:
        t1 = time.perf_counter()
        ep = h.load()
        t2 = time.perf_counter()
        assess(ep, task)
        t_assess += time.perf_counter() - t2
        reads.append(t2 - t1)
        frames += ep.n_frames
    total = time.perf_counter() - t0
    n = len(handles)
    print(f"3. {n} real episodes ({frames} frames) through the LeRobot reader: read "
          f"{sum(reads) * 1000:.0f} ms (the first {reads[0] * 1000:.0f} ms, with the imports "
          f"of pyarrow and PyAV; then {statistics.median(reads[1:]) * 1000:.1f} ms each), "
          f"assess {t_assess * 1000:.0f} ms ({t_assess / n * 1000:.1f} ms each)")
    print(f"  {n / total:.1f} episodes/s in all, {(n - 1) / (total - reads[0]):.1f}/s after "
          f"the first, {n / t_assess:.0f}/s for the assessment alone")


def write_episodes(folder: Path) -> Path:
    if (folder / "task.toml").is_file():
        return folder
    t0 = time.perf_counter()
    simulate(folder, n_good=70, n_bad=N_EPISODES - 71, n_experts=1, images=False, seed=1,
             duration=15.0)
    print(f"  wrote {N_EPISODES} episodes in {time.perf_counter() - t0:.1f} s to {folder}")
    return folder


def _env() -> dict[str, str]:
    """The environment of an installed program: compiled modules are cached
    (``PYTHONDONTWRITEBYTECODE``, set on some build machines, would make every run
    compile the package's modules again)."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def wall(argv: list[str], runs_: int) -> tuple[float, float, subprocess.CompletedProcess[bytes]]:
    """Best and median wall time of ``runs_`` runs of ``argv`` (after one warm-up run)."""
    times, last = [], subprocess.run(argv, capture_output=True, check=False, env=_env())
    for _ in range(runs_):
        t0 = time.perf_counter()
        last = subprocess.run(argv, capture_output=True, check=False, env=_env())
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), last


def in_process(folder: Path) -> None:
    """Where the time goes, stage by stage, in one process, the way ``analyze`` works:
    chunks of episodes read, then assessed together (``assess_many``)."""
    import orjson

    from dqaf_tui.analysis.pipeline import assess_many
    from dqaf_tui.session import Session
    from dqaf_tui.sources.detect import discover

    session = Session()
    handles = discover(folder)
    task, source = session.task_for(handles[0].path)
    backends = session.backends_for(task)
    with frozen_heap():
        freeze_heap()  # as ``analyze`` does
        t = dict.fromkeys(("read", "telemetry", "semantic", "rest of assess", "json"), 0.0)
        for start in range(0, len(handles), CHUNK):
            t0 = time.perf_counter()
            eps = [h.load() for h in handles[start:start + CHUNK]]
            t1 = time.perf_counter()
            reports = assess_many(eps, task, backends, session.context(source))
            t2 = time.perf_counter()
            for a in reports:
                orjson.dumps(a.model_dump(mode="json"))
            t3 = time.perf_counter()
            staged = sum(a.provenance.timings_ms.get(k, 0.0) for a in reports
                         for k in ("telemetry", "semantic")) / 1000
            t["read"] += t1 - t0
            t["telemetry"] += sum(a.provenance.timings_ms.get("telemetry", 0.0)
                                  for a in reports) / 1000
            t["semantic"] += sum(a.provenance.timings_ms.get("semantic", 0.0)
                                 for a in reports) / 1000
            t["rest of assess"] += (t2 - t1) - staged
            t["json"] += t3 - t2
    print(f"  in-process breakdown over the {len(handles)} episodes (s): "
          + ", ".join(f"{k} {v:.2f}" for k, v in t.items()))


def _untimed(stdout: bytes) -> list[dict[str, object]]:
    """The reports without their stage timings (the only part that may differ)."""
    import orjson

    reports = [orjson.loads(line) for line in stdout.splitlines()]
    for r in reports:
        r.get("provenance", {}).pop("timings_ms", None)
    return reports


def bench_cli(runs_: int, keep: Path | None) -> None:
    tmp = None
    if keep is None:
        tmp = Path(tempfile.mkdtemp(prefix="dqaf-bench-"))
        folder = tmp / "pick"
    else:
        folder = keep
    try:
        print(f"4. dqaf-tui analyze DIR --json --no-vlm over {N_EPISODES} simulated 15 s "
              "episodes")
        write_episodes(folder)
        startup, _, _ = wall([str(CLI), "--version"], runs_)
        imports, _, _ = wall([sys.executable, "-c", "import dqaf_tui.cli as c; "
                              "c.build_parser(); import dqaf_tui.commands.analyze"], runs_)
        argv = [str(CLI), "analyze", str(folder), "--json", "--no-vlm"]
        seq, seq_med, proc1 = wall([*argv, "--jobs", "1"], runs_)
        total, total_med, proc = wall(argv, runs_)
        lines = proc.stdout.splitlines()
        assert _untimed(proc1.stdout) == _untimed(proc.stdout), \
            "one process and several workers must print the same reports"
        sizes = np.array([len(x) for x in lines])
        print(f"  start-up: `dqaf-tui --version` {startup:.2f} s, imports of analyze "
              f"{imports:.2f} s; {available_cpus()} CPUs; best (median) of {runs_} runs")
        print(f"  one process (--jobs 1): wall time {seq:.2f} s ({seq_med:.2f} s), "
              f"{(seq - startup) / max(1, len(lines)) * 1000:.1f} ms per episode after "
              f"start-up: {verdict(seq, 2.0)}")
        print(f"  default ({default_jobs(len(lines))} workers): wall time {total:.2f} s "
              f"({total_med:.2f} s) for {len(lines)} JSON lines (exit {proc.returncode}, "
              f"median line {int(np.median(sizes))} bytes), {len(lines) / total:.0f} "
              f"episodes/s: {verdict(total, 2.0)}")
        in_process(folder)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=50, help="calls per in-process timing")
    ap.add_argument("--runs", type=int, default=5, help="subprocess runs (best and median)")
    ap.add_argument("--keep", type=Path, help="folder for the 100 episodes, reused")
    args = ap.parse_args(argv)
    bench_one(args.repeat)
    bench_real()
    bench_cli(args.runs, args.keep)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
