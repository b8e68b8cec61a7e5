"""Time of the telemetry metrics per episode: ``MetricInput.from_episode`` + ``compute``.

1. A synthetic 15 s, 30 Hz, 26-dim G1 Inspire episode with 6 segments of 2.5 s
   (target: under 5 ms per episode for the four metrics over the episode and its
   segments). Reported: best and median of ``--repeat`` runs.
2. The 12 real G1 episodes beside the project (``../shared/data/g1_inspire_pick_bottle``),
   skipped when absent: total and per-episode median.

Run: ``python bench/bench_metrics.py [--repeat 200]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dqaf_tui.analysis.metrics import MetricInput, compute
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import get_profile

ROOT = Path(__file__).resolve().parent.parent
REAL_DATA = ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle"
FPS = 30.0
PROFILE = get_profile("g1_inspire")


def synthetic_episode(seconds: float = 15.0, seed: int = 0) -> Episode:
    """Smooth arm motion with tracking noise, the right hand grasping twice."""
    rng = np.random.default_rng(seed)
    n = round(seconds * FPS)
    t = np.arange(n) / FPS
    lower, upper = PROFILE.limits()
    mid = (lower[:14] + upper[:14]) / 2
    cmd = np.ones((n, PROFILE.dim))
    cmd[:, :14] = mid + 0.3 * np.sin(2 * np.pi * rng.uniform(0.1, 0.5, 14) * t[:, None])
    cmd[:, :14] += rng.normal(0, 1e-3, (n, 14))
    cmd[:, 20:26] = (0.5 + 0.5 * np.cos(2 * np.pi * t / 7.5))[:, None]
    return Episode("synthetic", Path("synthetic"), SourceFormat.LEROBOT, PROFILE, FPS, t,
                   cmd.copy(), cmd)


def segments(n: int, fps: float, seconds: float = 2.5) -> list[tuple[int, int]]:
    step = round(seconds * fps)
    return [(a, min(a + step, n)) for a in range(0, n, step)]


def run_once(ep: Episode) -> None:
    inp = MetricInput.from_episode(ep)
    compute(inp, segments(inp.n, inp.fps))


def timed(fn: Callable[[], None], repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t0) * 1000.0)
    return out


def read_lerobot(path: Path) -> Episode:
    """One LeRobot v2.1 parquet episode of the real G1 Inspire dataset."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    arrays = {}
    for name in ("observation.state", "action"):
        flat = table.column(name).combine_chunks().flatten().to_numpy()
        arrays[name] = np.asarray(flat, dtype=np.float64).reshape(len(table), -1)
    t = table.column("timestamp").to_numpy().astype(np.float64)
    return Episode(path.stem, path, SourceFormat.LEROBOT, PROFILE, FPS, t,
                   arrays["observation.state"], arrays["action"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()

    ep = synthetic_episode()
    run_once(ep)  # warm the filter caches
    ms = timed(lambda: run_once(ep), args.repeat)
    print(f"synthetic 15 s / 30 Hz / 26 dims, 6 segments: best {min(ms):.2f} ms, "
          f"median {statistics.median(ms):.2f} ms per episode ({args.repeat} runs)")

    if not REAL_DATA.is_dir():
        print(f"real data: skipped ({REAL_DATA} not found)")
        return
    real = [read_lerobot(f) for f in sorted((REAL_DATA / "data").glob("chunk-*/*.parquet"))]
    per = [statistics.median(timed(lambda e=e: run_once(e), 20)) for e in real]
    frames = sum(e.n_frames for e in real)
    print(f"real G1 data: {len(real)} episodes, {frames} frames: {sum(per):.1f} ms in all, "
          f"median {statistics.median(per):.2f} ms per episode (median of 20 runs each)")


if __name__ == "__main__":
    main()
