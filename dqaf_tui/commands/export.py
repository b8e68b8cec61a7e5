"""``dqaf-tui export DIR``: a reproducible manifest of the episodes that pass a filter.

Uses the assessments in DIR's store (``DIR/.dqaf`` or ``--state-dir``), assessing
whatever is missing or outdated first. One row per episode: key, path, task, operator,
score, telemetry score, verdict, major/minor errors, duration, frames, assessment id,
tool version, and the decision in force (action, who, when, the assessment it referred
to, whether it was made on an older assessment, feedback shown).

Filters: ``--accepted`` (current decision is accept), ``--min-score Q`` (score >= Q),
``--verdict pass|fail``, ``--task T``, ``--operator O``, ``--exclude-experts``.
``--task`` takes a task name, or a task file (``*.toml``): then that file is also used
to assess the episodes still to assess, and the manifest keeps the episodes of its task.

Rows are sorted by score descending, then key; the same filter on the same store gives
the same bytes (no export time in it, floats rounded to 6 decimals). ``--format jsonl``
(default, one JSON object per line) or ``csv`` (with a header); ``--out FILE`` writes
there instead of stdout.

``--lerobot OUT`` writes the selected episodes as a LeRobot dataset in the new folder
OUT instead (format v3.0, or ``--lerobot-version 2.1``): telemetry as parquet with the
robot profile's joint names, camera streams as video, per-episode metadata and
statistics of the frames kept, the assessment's score, verdict and decision as
``dqaf/...`` episode columns, and ``OUT/meta/dqaf_manifest.json``: every episode kept or
dropped, and why. ``--trim-idle`` cuts each episode's idle lead-in and lead-out (the
report's trim); ``--no-video`` leaves the cameras out. The same store, recordings and
options give the same parquet and metadata bytes. OUT must be new or empty
(``--overwrite`` replaces an earlier export) and not inside DIR.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.analytics.manifest import FORMATS
from dqaf_tui.commands.collect import add_store_options, collect_records, session_for
from dqaf_tui.commands.common import add_executor_option
from dqaf_tui.commands.state_log import logged
from dqaf_tui.errors import UsageError

if TYPE_CHECKING:
    from dqaf_tui.analytics.collect import Collected
    from dqaf_tui.analytics.manifest import Filter
    from dqaf_tui.analytics.records import EpisodeRecord

TASK_HELP = ("task name to keep, or a task file (*.toml): used to assess episodes still to "
             "assess, keeping the episodes of its task")


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("export", help="write a manifest of filtered, assessed episodes",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", type=Path, metavar="DIR", help="recordings folder")
    p.add_argument("--accepted", action="store_true",
                   help="only episodes whose current decision is accept")
    p.add_argument("--min-score", type=float, metavar="Q", help="only episodes with score >= Q")
    p.add_argument("--verdict", choices=("pass", "fail"), help="only episodes with this verdict")
    p.add_argument("--operator", metavar="O", help="only episodes of this operator")
    p.add_argument("--exclude-experts", action="store_true",
                   help="leave out episodes under experts/ folders")
    p.add_argument("--format", choices=FORMATS, default="jsonl", help="jsonl (default) or csv")
    p.add_argument("--out", type=Path, metavar="FILE", help="write the manifest here")
    p.add_argument("--lerobot", type=Path, metavar="OUT",
                   help="write the selected episodes as a LeRobot dataset in folder OUT")
    p.add_argument("--lerobot-version", choices=("3.0", "2.1"), default="3.0",
                   help="LeRobot format of --lerobot (default 3.0)")
    p.add_argument("--trim-idle", action="store_true",
                   help="with --lerobot: cut each episode's idle lead-in and lead-out")
    p.add_argument("--no-video", action="store_true",
                   help="with --lerobot: telemetry only, no camera streams")
    p.add_argument("--overwrite", action="store_true",
                   help="with --lerobot: replace an earlier export in OUT")
    add_store_options(p, task_help=TASK_HELP, task_metavar="T")
    add_executor_option(p)
    p.set_defaults(run=run)


def task_option(value: str | None) -> tuple[Path | None, str | None]:
    """``--task`` as (task file, task name to keep): a ``*.toml`` value or an existing
    file is a task file, anything else a task name."""
    if not value:
        return None, None
    path = Path(value)
    if path.suffix.lower() != ".toml" and not path.is_file():
        return None, value
    if not path.is_file():
        raise UsageError(f"--task {value}: no such task file")
    from dqaf_tui.task import load_task

    return path, load_task(path).name


def refresh(args: argparse.Namespace, task_file: Path | None,
            ) -> tuple[Collected, list[EpisodeRecord]]:
    """The assessing step: assess what is missing or outdated under DIR into its store,
    and return the records of the episodes found."""
    return collect_records(args, task_file)


def _check_lerobot_options(args: argparse.Namespace) -> None:
    if args.lerobot is None:
        for flag, given in (("--trim-idle", args.trim_idle), ("--no-video", args.no_video),
                            ("--overwrite", args.overwrite)):
            if given:
                raise UsageError(f"{flag} goes with --lerobot OUT")
        return
    out, root = args.lerobot.resolve(), Path(args.dir).resolve()
    if out == root or root in out.parents:
        raise UsageError(f"--lerobot {args.lerobot}: must not be inside {args.dir} (it would "
                         "be found as recordings)")
    if out.exists() and not out.is_dir():
        raise UsageError(f"--lerobot {args.lerobot}: exists and is not a folder")


@logged
def run(args: argparse.Namespace) -> int:
    from dqaf_tui.analytics.manifest import Filter, manifest_rows, serialize

    if args.min_score is not None and args.min_score != args.min_score:
        raise UsageError("--min-score must be a number")
    _check_lerobot_options(args)
    task_file, task_name = task_option(args.task)
    collected, records = refresh(args, task_file)
    flt = Filter(accepted=args.accepted, min_score=args.min_score, verdict=args.verdict,
                 task=task_name, operator=args.operator, experts=not args.exclude_experts)
    if args.lerobot is not None:
        return _lerobot(args, task_file, collected, records, flt)
    rows = manifest_rows(records, flt)
    data = serialize(rows, args.format)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes(data)
    else:
        sys.stdout.buffer.write(data)
        sys.stdout.flush()
    where = f" to {args.out}" if args.out is not None else ""
    print(f"{len(rows)} of {len(collected.keys)} assessed episodes listed{where}",
          file=sys.stderr)
    return 1 if collected.failures else 0


def _lerobot(args: argparse.Namespace, task_file: Path | None, collected: Collected,
             records: list[EpisodeRecord], flt: Filter) -> int:
    """``--lerobot OUT``: plan and write the dataset, then say what it holds."""
    from dqaf_tui.commands.progress import ProgressReporter
    from dqaf_tui.curation.lerobot_export import (
        ExportOptions,
        RecordLoader,
        plan_export,
        write_export,
    )
    from dqaf_tui.curation.lerobot_layout import VERSIONS

    options = ExportOptions(version=VERSIONS[args.lerobot_version], trim_idle=args.trim_idle,
                            video=not args.no_video)
    load = RecordLoader(session_for(args, task_file))
    plan = plan_export(records, flt, options, load, collected.failures, collected.in_progress)
    selection = {"accepted": args.accepted, "min_score": args.min_score,
                 "verdict": args.verdict, "task": flt.task, "operator": args.operator,
                 "exclude_experts": args.exclude_experts}
    with ProgressReporter(enabled=sys.stderr.isatty()) as progress:
        result = write_export(args.lerobot, plan, options, load, selection,
                              str(Path(args.dir).resolve()), overwrite=args.overwrite,
                              progress=progress.advance)
    if args.out is not None:
        from dqaf_tui.analytics.manifest import manifest_rows, serialize

        kept = {row["key"] for row in result.manifest["kept"]}
        rows = [r for r in manifest_rows(records, flt) if r["key"] in kept]
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes(serialize(rows, args.format))
    print(f"{result.episodes} episodes ({result.frames} frames) written to {result.out} as "
          f"LeRobot {options.version}; {len(result.manifest['dropped'])} left out "
          f"(reasons in {result.out / 'meta' / 'dqaf_manifest.json'})", file=sys.stderr)
    return 1 if collected.failures else 0
