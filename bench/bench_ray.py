"""Throughput of the executors of ``dqaf-tui analyze --no-vlm``: episodes per second of
the local path (one process, and the default forked workers) and of Ray tasks on a
local Ray with 1 and with 2 workers (``--executor ray --jobs N``).

Over the sample task folder repeated ``--copies`` times (hard links in a temporary
folder: 13 episodes each, its experts included) and, when present, the 12 real G1
episodes beside the project (``../shared/data/g1_inspire_pick_bottle``) named
``--real-copies`` times. In this process, the way ``analyze`` works: the handles found
once, then a fresh session and ``Executor(...).assess`` consumed, each report turned
into its JSON line. Ray's start-up (``ray.init``) is timed apart; its first pass
(each worker process starting and importing dqaf_tui) and a second, steady pass are
both printed. Every run's reports are checked equal to the one-process run's (timings
aside).

Run: ``python bench/bench_ray.py [--copies 8] [--real-copies 8]`` (needs the ``ray``
extra: ``pip install -e '.[ray]'``).
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import orjson

from dqaf_tui.batch import Executor, available_cpus, default_jobs
from dqaf_tui.handles import Handle, discover_all
from dqaf_tui.session import Session

ROOT = Path(__file__).resolve().parent.parent
SAMPLE = ROOT / "sample_episodes" / "pick_can"
REAL_DATA = ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle"


def one_pass(executor: Executor, handles: Sequence[Handle]) -> tuple[float, list[bytes]]:
    """Wall time of assessing every handle with ``executor``, and the untimed lines."""
    t0 = time.perf_counter()
    lines = [orjson.dumps(r.model_dump(mode="json"))
             for r in executor.assess(Session(), handles)]
    elapsed = time.perf_counter() - t0
    return elapsed, [_untimed(x) for x in lines]


def _untimed(line: bytes) -> bytes:
    doc = orjson.loads(line)
    doc.get("provenance", {}).pop("timings_ms", None)
    return orjson.dumps(doc)


def _rate(n: int, seconds: float) -> str:
    return f"{n / seconds:6.1f} episodes/s ({seconds:5.2f} s)"


def bench(name: str, handles: Sequence[Handle]) -> None:
    import ray

    n = len(handles)
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    print(f"{name}: {n} episodes, {available_cpus()} CPUs (load average {load}: other "
          "processes take their share; Ray's driver and workers are several processes)")
    one_pass(Executor(jobs=1), handles[:16])  # warm-up: imports, the readers' first call
    t1, ref = one_pass(Executor(jobs=1), handles)
    print(f"  local, one process        {_rate(n, t1)}")
    jobs = default_jobs(n)
    t, got = one_pass(Executor(), handles)
    assert got == ref, "forked workers changed the reports"
    print(f"  local, {jobs} forked workers  {_rate(n, t)}")
    for workers in (1, 2):
        t0 = time.perf_counter()
        ray.init(address="local", num_cpus=workers, include_dashboard=False,
                 log_to_driver=False, logging_level=logging.WARNING)
        started = time.perf_counter() - t0
        try:
            executor = Executor(kind="ray", jobs=workers)
            first, got = one_pass(executor, handles)
            assert got == ref, "Ray tasks changed the reports"
            steady, got = one_pass(executor, handles)
            assert got == ref, "Ray tasks changed the reports"
        finally:
            ray.shutdown()
        print(f"  ray, {workers} worker{'s' if workers > 1 else ' '}          "
              f"{_rate(n, steady)} steady; first pass {_rate(n, first)}; "
              f"ray.init {started:.1f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--copies", type=int, default=8, help="copies of the sample task folder")
    ap.add_argument("--real-copies", type=int, default=8,
                    help="times the real dataset is named")
    args = ap.parse_args(argv)
    try:
        import ray  # noqa: F401
    except ImportError:
        print("bench_ray: needs Ray: pip install -e '.[ray]'")
        return 1
    tmp = Path(tempfile.mkdtemp(prefix="dqaf-bench-ray-"))
    try:
        for i in range(args.copies):
            shutil.copytree(SAMPLE, tmp / f"pick_{i}", copy_function=os.link)
        session = Session()
        paths = sorted(tmp.iterdir())
        bench(f"sample_episodes/pick_can x {args.copies}", list(discover_all(paths, session)))
        if REAL_DATA.is_dir():
            handles = list(discover_all([REAL_DATA] * args.real_copies, session))
            bench(f"real G1 LeRobot dataset x {args.real_copies}", handles)
        else:
            print(f"real episodes: skipped ({REAL_DATA} not found)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
