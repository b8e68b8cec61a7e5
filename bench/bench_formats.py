"""Read time per episode for each episode format.

    python bench/bench_formats.py [--real PATH] [--seconds 60] [--repeat 3]

1. The real G1 Inspire LeRobot dataset (default ``../shared/data/g1_inspire_pick_bottle``
   beside the project): the time to open it and read its 12 episodes with
   ``discover`` + ``load`` (videos probed, not decoded), once cold (the first read in
   the process, library imports counted apart) and once warm. Budget: 0.5 s for all 12.
2. One synthetic G1 Inspire episode of ``--seconds`` at 30 Hz written in every format
   (xr_teleoperate folder without images, LeRobot v2.1 and v3.0, MCAP CDR and JSON):
   the best of ``--repeat`` reads, per format.

Exit status 1 when the real dataset's 12 episodes take longer than the budget.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the fixture writers

BUDGET_S = 0.5


def _read_all(path: Path) -> tuple[float, list[float], int]:
    from dqaf_tui.sources.detect import discover

    t0 = time.perf_counter()
    handles = discover(path)
    per = []
    for h in handles:
        t = time.perf_counter()
        h.load()
        per.append(time.perf_counter() - t)
    return time.perf_counter() - t0, per, len(handles)


def bench_real(path: Path) -> bool:
    t = time.perf_counter()
    import av  # noqa: F401
    import pyarrow.compute
    import pyarrow.parquet  # noqa: F401

    imports = time.perf_counter() - t
    cold, per, n = _read_all(path)
    warm, _, _ = _read_all(path)
    print(f"real LeRobot dataset {path.name}: {n} episodes")
    print(f"  imports (pyarrow, av)     {imports * 1000:8.1f} ms (once per process)")
    print(f"  read all, cold            {cold * 1000:8.1f} ms  "
          f"({cold / n * 1000:.1f} ms per episode; slowest {max(per) * 1000:.1f} ms)")
    print(f"  read all, warm            {warm * 1000:8.1f} ms  ({warm / n * 1000:.1f} ms "
          "per episode)")
    ok = cold < BUDGET_S
    print(f"  budget {BUDGET_S * 1000:.0f} ms for all episodes: {'ok' if ok else 'OVER'}")
    return ok


def bench_synthetic(seconds: float, repeat: int) -> None:
    from fixtures_writers import (
        G1_INSPIRE,
        synthetic_episode,
        write_lerobot,
        write_mcap,
        write_xr_episode,
    )

    from dqaf_tui.sources.detect import discover

    ep = synthetic_episode(n=int(seconds * 30), seed=1)
    names = list(G1_INSPIRE.joint_names)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        paths = {
            "xr_teleoperate (data.json)": write_xr_episode(d / "xr" / "episode_0001", ep),
            "LeRobot v2.1": write_lerobot(d / "v21", [ep]),
            "LeRobot v3.0": write_lerobot(d / "v30", [ep], version="v3.0"),
            "MCAP, CDR channels": write_mcap(d / "cdr.mcap", ep, names),
            "MCAP, JSON channels": write_mcap(d / "json.mcap", ep, names, encoding="json"),
        }
        print(f"synthetic G1 Inspire episode, {seconds:g} s at 30 Hz ({ep.n} frames), "
              f"best of {repeat}:")
        for label, path in paths.items():
            best = float("inf")
            for _ in range(repeat):
                t = time.perf_counter()
                (handle,) = discover(path)
                handle.load()
                best = min(best, time.perf_counter() - t)
            print(f"  {label:<28}{best * 1000:8.1f} ms")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", type=Path,
                    default=ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    ok = True
    if args.real.is_dir():
        ok = bench_real(args.real)
    else:
        print(f"real dataset not found at {args.real}: skipped")
    bench_synthetic(args.seconds, args.repeat)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
