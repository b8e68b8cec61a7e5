"""``dqaf-tui calibrate EXPERT_PATH... --task TASK.toml``: thresholds from experts.

Measures every expert episode, sets per-metric thresholds and spreads at the episode
and segment level (``analysis.calibration``) and writes them into the task file's
``[thresholds]`` table with their provenance, saying which thresholds fell back to
their physical floor because the experts' values said nothing. Fewer than 5 experts: a
warning. Unless the task file already lists ``[reference].episodes``, the
``--references`` (3) most representative experts (``analysis.reference_choice``) are
written there; the captioned ``[reference].episode`` stays the first. References the
task file names that cannot be read (paths are relative to the task file, so a task
file copied elsewhere loses them) are warned about: episodes judged with it would get
no progress trace.
``--episodes SPEC`` takes only those episodes of each LeRobot dataset EXPERT_PATH, by
``episode_index`` (``0-5,9``, ``6-``; an index a dataset lacks, or a path that is not
a dataset, is a usage error), e.g. to calibrate on some episodes and judge the rest.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.commands.common import add_episodes_option
from dqaf_tui.errors import DqafError, UsageError

if TYPE_CHECKING:
    from dqaf_tui.episode import Episode
    from dqaf_tui.task import Task, Thresholds

#: Representative experts kept as references (``analysis.reference_choice``).
DEFAULT_REFERENCES = 3


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("calibrate", help="set a task's thresholds from expert episodes",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", type=Path, metavar="EXPERT_PATH")
    p.add_argument("--task", type=Path, required=True, metavar="TASK.toml")
    p.add_argument("--percentile", type=float, default=95.0,
                   help="percentile of the experts' values used as threshold (default 95)")
    p.add_argument("--references", type=int, default=DEFAULT_REFERENCES, metavar="K",
                   help="representative experts to use as references when the task file "
                        f"lists none in [reference].episodes (default {DEFAULT_REFERENCES}; "
                        "0: leave the references alone)")
    add_episodes_option(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from dqaf_tui.analysis.calibration import (
        MIN_EXPERTS,
        calibrate_episodes,
        relative_ids,
        write_thresholds,
    )
    from dqaf_tui.episode import SourceFormat
    from dqaf_tui.sources.detect import discover
    from dqaf_tui.sources.selection import select_episodes
    from dqaf_tui.task import load_task

    if not 0 < args.percentile <= 100:
        raise UsageError("--percentile must be in (0, 100]")
    if args.references < 0:
        raise UsageError("--references must be 0 or more")
    if not args.task.is_file():
        raise UsageError(f"--task {args.task}: no such task file")
    task = load_task(args.task)
    from dqaf_tui.commands.summary import reference_problems

    for problem in reference_problems(args.task):
        print(f"warning: reference {problem} cannot be read: episodes assessed with "
              f"{args.task} get no progress trace (paths in [reference] are relative to "
              "the task file)", file=sys.stderr)
    episodes, paths, names, failed = [], [], [], 0
    for path in args.paths:
        try:
            handles = discover(path, robot_hint=task.robot, mcap_topics=task.mcap)
        except DqafError as e:
            print(f"error: {e}", file=sys.stderr)
            failed += 1
            continue
        for h in select_episodes(handles, args.episodes, path):
            try:
                episodes.append(h.load())
            except DqafError as e:
                print(f"error: {e}", file=sys.stderr)
                failed += 1
                continue
            paths.append(Path(h.path))
            # the episodes of a LeRobot dataset share its root: name each one
            names.append(f"#{h.id}" if h.format is SourceFormat.LEROBOT else "")
    if not episodes:
        print("error: no expert episode could be read: thresholds unchanged", file=sys.stderr)
        return 1
    if len(episodes) < MIN_EXPERTS:
        print(f"warning: only {len(episodes)} expert episodes; {MIN_EXPERTS}+ give "
              "more reliable thresholds", file=sys.stderr)
    ids = [p + n for p, n in zip(relative_ids(paths, args.task), names, strict=True)]
    th = calibrate_episodes(episodes, ids, args.percentile, task.analysis.segment_seconds)
    _choose_references(args, task, episodes, paths, ids)  # first: [thresholds] stays last
    write_thresholds(args.task, th)
    _print(th, args.task)
    return 1 if failed else 0


def _choose_references(args: argparse.Namespace, task: Task, episodes: list[Episode],
                       paths: list[Path], ids: list[str]) -> None:
    """Add ``--references`` medoid experts to ``[reference].episodes`` unless the task
    file lists some already; the captioned ``[reference].episode`` stays first (module
    ``analysis.reference_choice``)."""
    from dqaf_tui.analysis.calibration import relative_ids, write_references
    from dqaf_tui.analysis.reference_choice import choose

    ref = task.reference
    if args.references == 0 or (ref is not None and ref.episodes):
        if ref is not None and ref.episodes and args.references:
            print(f"references: the task file lists {len(ref.all_episodes)}; unchanged",
                  file=sys.stderr)
        return
    captioned = ref.episode if ref is not None else None
    primary = captioned.resolve() if captioned is not None else None
    first = next((i for i, (p, n) in enumerate(zip(paths, ids, strict=True))
                  if primary is not None and p.resolve() == primary and "#" not in n), None)
    if primary is not None and first is None:  # the captioned one is no expert here
        chosen = choose(episodes, args.references - 1) if args.references > 1 else []
    else:
        chosen = choose(episodes, args.references, first)
    picked = [ids[next(i for i, e in enumerate(episodes) if e is c)] for c in chosen]
    if captioned is None:
        write_references(args.task, picked[0], picked[1:])
        shown = picked
    else:
        write_references(args.task, None, picked[1:] if first is not None else picked)
        shown = [*relative_ids([captioned], args.task),
                 *(picked[1:] if first is not None else picked)]
    print(f"references written to {args.task}: {', '.join(shown)}"
          + ("" if len(shown) > 1 else " (only one: progress is steadier with 3-5)"),
          file=sys.stderr)


def _print(th: Thresholds, task_file: Path) -> None:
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
    console = Console(stderr=True)
    console.print(t)
    if th.static_min_run_s is not None:
        console.print(f"shortest hesitation: {th.static_min_run_s:g} s (the experts' longest "
                      "still run inside the task, at least 1 s)", highlight=False)
    for why in th.floored:
        console.print(f"floor used for {why}", highlight=False)
