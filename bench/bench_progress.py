"""Kinematic progress timings on a synthetic 15 s G1 episode.

    python bench/bench_progress.py [--repeat 20]

Builds a 15 s, 30 fps episode (minimum-jerk reaches of the right arm through five
phases) and references (time-warped copies), then prints the median time in ms of:

- setup:     ``KinematicProgress(references, task)`` (once per task: normalization,
             reference-to-reference DTW, anomaly calibration);
- trace:     the semantic trace at every 2.5 s (``update_times``), one alignment;
- update:    one causal ``update`` at the end (what a live update costs);
- anomalies: ``trace_anomalies`` on that trace;
- feedback:  the template feedback of the assessment;
- assess:    the whole assessment with the kinematic backend (telemetry included);

for 1 and 3 references, as ``median/min`` over the repeats (the minimum is the
uncontended figure on a busy machine). Target: the kinematic part (trace + anomalies +
feedback) of a 15 s episode under 50 ms.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dqaf_tui.analysis.anomalies import trace_anomalies
from dqaf_tui.analysis.backends import update_times
from dqaf_tui.analysis.feedback import TemplateFeedback
from dqaf_tui.analysis.pipeline import Backends, assess
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile
from dqaf_tui.task import Reference, ReferenceFrame, Task

FPS = 30.0
WAYPOINTS = np.array([[-0.2, -0.2, 0.0, 1.0, 0.0, 0.0, 0.0],
                      [-0.9, -0.5, 0.3, 0.4, 0.3, -0.3, 0.2],
                      [-1.0, -0.45, 0.35, 0.35, 0.6, -0.4, 0.5],
                      [-1.4, -0.3, 0.1, 0.7, 0.4, -0.1, 0.3],
                      [-0.8, -0.9, -0.4, 0.6, -0.2, 0.3, -0.3],
                      [-0.4, -0.1, -0.2, 0.9, 0.1, 0.2, -0.1]])
PHASES = np.array([3.0, 2.0, 3.0, 3.0, 3.0])
PLAN = ["Reach the can", "Grasp the can", "Lift the can", "Put the can down", "Release it"]


def episode(factor: float, seed: int) -> Episode:
    """The five phases, each ``factor`` times as long, plus a 1 s hold."""
    parts = []
    for k, d in enumerate(PHASES * factor):
        s = np.linspace(0, 1, round(d * FPS), endpoint=False)[:, None]
        parts.append(WAYPOINTS[k] + (WAYPOINTS[k + 1] - WAYPOINTS[k]) *
                     (10 * s**3 - 15 * s**4 + 6 * s**5))
    parts.append(np.repeat(WAYPOINTS[-1][None], round(FPS), axis=0))
    right = np.concatenate(parts)
    prof = get_profile("g1_inspire")
    rng = np.random.default_rng(seed)
    x = np.zeros((len(right), prof.dim))
    x[:, 7:14] = right + rng.normal(0, 0.003, right.shape)
    x[:, 14:] = 1.0
    return Episode(id=f"bench_{seed}", path=Path("bench"), source_format=SourceFormat.LEROBOT,
                   robot=prof, fps=FPS, t=np.arange(len(x)) / FPS, state=x, command=x.copy())


def timed_ms(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """``(median, min)`` wall time of ``fn`` in ms over ``repeat`` calls."""
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1000.0)
    return statistics.median(out), min(out)


def fmt(t: tuple[float, float]) -> str:
    return f"{t[0]:.1f}/{t[1]:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    starts = np.r_[0.0, np.cumsum(PHASES)[:-1]]
    task = Task(name="bench", plan=PLAN, reference=Reference(frames=[
        ReferenceFrame(t=float(s), subtask=k + 1, caption=PLAN[k]) for k, s in enumerate(starts)]))
    query = episode(1.0, seed=0)                     # 14 s of motion + 1 s hold = 15 s
    refs = [episode(1.0, seed=1), episode(0.85, seed=2), episode(1.2, seed=3)]
    times = update_times(query.duration, 2.5)
    print(f"episode {query.duration:.1f} s, {query.n_frames} frames, {len(times)} updates")
    for n in (1, 3):
        kp = KinematicProgress(refs[:n], task)
        setup = timed_ms(lambda n=n: KinematicProgress(refs[:n], task), max(3, args.repeat // 4))
        trace = kp.trace(query, task, times)
        t_trace = timed_ms(lambda kp=kp: kp.trace(query, task, times), args.repeat)
        t_update = timed_ms(lambda kp=kp: kp.update(query, task, query.duration), args.repeat)
        t_anom = timed_ms(lambda tr=trace: trace_anomalies(tr, len(PLAN), query.duration),
                          args.repeat)
        report = assess(query, task, Backends(semantic=kp))
        t_fb = timed_ms(lambda r=report: TemplateFeedback().write(r, task), args.repeat)
        t_assess = timed_ms(lambda kp=kp: assess(query, task, Backends(semantic=kp)),
                            max(3, args.repeat // 4))
        kin = tuple(a + b + c for a, b, c in zip(t_trace, t_anom, t_fb, strict=True))
        print(f"{n} reference(s), ms median/min: setup {fmt(setup)} | trace {fmt(t_trace)} | "
              f"update {fmt(t_update)} | anomalies {t_anom[0]:.2f} | feedback {t_fb[0]:.2f} | "
              f"assess {fmt(t_assess)} | kinematic total {fmt(kin)} "  # type: ignore[arg-type]
              f"({'within' if kin[0] < 50 else 'over'} the 50 ms target)")


if __name__ == "__main__":
    main()
