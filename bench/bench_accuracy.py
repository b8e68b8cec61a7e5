"""Accuracy on real G1 episodes the thresholds and references were not made from.

    python bench/bench_accuracy.py [--show-misses]

The setting and the defects are those of ``tests/accuracy_real.py``: calibrated on the
5 smoothest of the 12 real episodes (``../shared/data/g1_inspire_pick_bottle``), 3
references chosen among them, the 7 others judged clean (as recorded, with long idle
ends, slower, faster) and with defects injected. Prints which episodes calibrated and
which were judged, then per defect kind the recall (major evidence of the right kind
in the right window), the share of clean takes without any major error, verdict
precision and recall (a take should fail when incomplete or carrying four defects),
and the time per assessment. ``--splits N`` then repeats the figures for N other
choices of the 5 experts (the first five, the last five, then random ones): how much
they depend on which takes calibrated.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402
from accuracy_real import TELEMETRY_KINDS, cases, figures, judge, setting  # noqa: E402

from dqaf_tui.sources.lerobot import read_lerobot_dataset  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--show-misses", action="store_true",
                    help="list the cases that were missed or falsely flagged")
    ap.add_argument("--splits", type=int, default=0, metavar="N",
                    help="also judge with N other sets of 5 experts")
    args = ap.parse_args()
    if not args.data.is_dir():
        print(f"no dataset at {args.data}", file=sys.stderr)
        return 2
    episodes = list(read_lerobot_dataset(args.data, robot_hint="g1_inspire"))
    s = setting(episodes)
    print("calibrated on:", " ".join(e.id for e in s.experts))
    print("references:   ", " ".join(e.id for e in s.references))
    print("judged:       ", " ".join(e.id for e in s.judged))
    todo = cases(s.judged)
    t0 = time.perf_counter()
    out = judge(s, todo)
    per = (time.perf_counter() - t0) * 1000.0 / len(todo)
    f = figures(out)
    print(f"\n{len(todo)} assessments, {per:.1f} ms each")
    print(f"clean takes without any major error: {f.clean_without_major:.1%} "
          f"of {f.clean_n}")
    print(f"{'defect':<16}{'recall':>8}")
    for kind, r in f.recall.items():
        print(f"{kind:<16}{r:>8.1%}")
    print(f"telemetry defects ({', '.join(TELEMETRY_KINDS)}): {f.telemetry_recall:.1%}")
    print(f"incomplete takes failed: {f.incomplete_failed:.1%}")
    print(f"verdict precision {f.verdict_precision:.1%}, recall {f.verdict_recall:.1%}")
    if args.show_misses:
        for o in out:
            missed = [k for k, ok in o.found.items() if not ok]
            wrong = (o.report.verdict == "fail") != o.case.should_fail
            extra = o.case.kind == "clean" and o.majors
            if missed or wrong or extra:
                majors = ", ".join(f"{e.metric}@{e.t_start:.1f}-{e.t_end:.1f}"
                                   for e in o.majors)
                trace = o.report.semantic_trace
                final = f"{trace[-1].progress:.0f}" if trace else "-"
                print(f"  {o.case.label:<34}{o.case.kind:<16}{o.report.verdict:<5} "
                      f"missed={missed} major=[{majors}] final progress {final}")
    if args.splits:
        print(f"\n{'experts':<18}{'clean':>7}{'telem.':>8}{'retrace':>9}{'cut':>6}"
              f"{'precision':>11}{'recall':>8}")
        for idx in other_splits(len(episodes), args.splits):
            fs = figures(judge(s := setting(episodes, idx), cases(s.judged)))
            print(f"{','.join(map(str, idx)):<18}{fs.clean_without_major:>7.0%}"
                  f"{fs.telemetry_recall:>8.0%}{fs.recall['retrace']:>9.0%}"
                  f"{fs.recall['cut']:>6.0%}{fs.verdict_precision:>11.0%}"
                  f"{fs.verdict_recall:>8.0%}")
    return 0


def other_splits(n: int, count: int) -> list[list[int]]:
    """The first five, the last five, then random sets of five (fixed seed)."""
    rng = np.random.default_rng(5)
    out = [list(range(5)), list(range(n - 5, n))]
    while len(out) < count:
        out.append(sorted(int(i) for i in rng.choice(n, 5, replace=False)))
    return out[:count]


if __name__ == "__main__":
    raise SystemExit(main())
