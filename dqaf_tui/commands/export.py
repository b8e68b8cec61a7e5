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
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dqaf_tui.analytics.manifest import FORMATS
from dqaf_tui.commands.collect import add_store_options, collect_records
from dqaf_tui.commands.state_log import logged
from dqaf_tui.errors import UsageError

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
    add_store_options(p, task_help=TASK_HELP, task_metavar="T")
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


@logged
def run(args: argparse.Namespace) -> int:
    from dqaf_tui.analytics.manifest import Filter, manifest_rows, serialize

    if args.min_score is not None and args.min_score != args.min_score:
        raise UsageError("--min-score must be a number")
    task_file, task_name = task_option(args.task)
    collected, records = collect_records(args, task_file)
    flt = Filter(accepted=args.accepted, min_score=args.min_score, verdict=args.verdict,
                 task=task_name, operator=args.operator, experts=not args.exclude_experts)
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
