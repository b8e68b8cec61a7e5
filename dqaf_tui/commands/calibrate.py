"""``dqaf-tui calibrate EXPERT_PATH... --task TASK.toml``: thresholds from experts.

Measures every expert episode, sets per-metric thresholds and spreads at the episode
and segment level (``analysis.calibration``) and writes them into the task file's
``[thresholds]`` table with their provenance. Fewer than 5 experts: a warning.
``--episodes SPEC`` takes only those episodes of each LeRobot dataset EXPERT_PATH, by
``episode_index`` (``0-5,9``, ``6-``; an index a dataset lacks, or a path that is not
a dataset, is a usage error), e.g. to calibrate on some episodes and judge the rest.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dqaf_tui.commands.common import add_episodes_option
from dqaf_tui.errors import DqafError, UsageError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="set a task's thresholds from expert episodes",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", type=Path, metavar="EXPERT_PATH")
    p.add_argument("--task", type=Path, required=True, metavar="TASK.toml")
    p.add_argument("--percentile", type=float, default=95.0,
                   help="percentile of the experts' values used as threshold (default 95)")
    add_episodes_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from dqaf_tui.analysis.calibration import MIN_EXPERTS, calibrate, relative_ids, write_thresholds
    from dqaf_tui.analysis.telemetry import measure
    from dqaf_tui.episode import SourceFormat
    from dqaf_tui.sources.detect import discover
    from dqaf_tui.sources.selection import select_episodes
    from dqaf_tui.task import load_task

    if not 0 < args.percentile <= 100:
        raise UsageError("--percentile must be in (0, 100]")
    if not args.task.is_file():
        raise UsageError(f"--task {args.task}: no such task file")
    task = load_task(args.task)
    measurements, paths, names, failed = [], [], [], 0
    for path in args.paths:
        try:
            handles = discover(path, robot_hint=task.robot, mcap_topics=task.mcap)
        except DqafError as e:
            print(f"error: {e}", file=sys.stderr)
            failed += 1
            continue
        for h in select_episodes(handles, args.episodes, path):
            try:
                ep = h.load()
            except DqafError as e:
                print(f"error: {e}", file=sys.stderr)
                failed += 1
                continue
            measurements.append(measure(ep, task.analysis.segment_seconds))
            paths.append(Path(h.path))
            # the episodes of a LeRobot dataset share its root: name each one
            names.append(f"#{h.id}" if h.format is SourceFormat.LEROBOT else "")
    if not measurements:
        print("error: no expert episode could be read: thresholds unchanged", file=sys.stderr)
        return 1
    if len(measurements) < MIN_EXPERTS:
        print(f"warning: only {len(measurements)} expert episodes; {MIN_EXPERTS}+ give "
              "more reliable thresholds", file=sys.stderr)
    ids = [p + n for p, n in zip(relative_ids(paths, args.task), names, strict=True)]
    th = calibrate(measurements, ids, args.percentile, task.analysis.segment_seconds)
    write_thresholds(args.task, th)
    _print(th, args.task)
    return 1 if failed else 0


def _print(th, task_file: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"thresholds written to {task_file} ({th.n_experts} experts, "
                    f"P{th.percentile:g})")
    for col in ("metric", "episode θ", "episode w", "segment θ", "segment w"):
        t.add_column(col)
    for name in th.segment:
        e, s = th.episode.get(name), th.segment[name]
        t.add_row(name, f"{e.threshold:.4g}" if e else "-", f"{e.spread:.4g}" if e else "-",
                  f"{s.threshold:.4g}", f"{s.spread:.4g}")
    Console(stderr=True).print(t)
