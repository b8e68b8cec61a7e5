"""``dqaf-tui analyze PATH...``: assess episodes and print their reports.

- ``--json``: one JSON report per line on stdout, one line per episode, in input
  order; an episode that cannot be read or assessed prints a line with ``"error"``.
- Without ``--json``: a table (episode, duration, score, verdict, errors, worst
  evidence). Progress and warnings go to stderr (a progress bar on a terminal).
- ``--out DIR``: also writes ``<episode-id>.json`` per episode.
- Exit status: 0 when every episode was assessed, 1 when one or more could not be.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from pathlib import Path

import orjson

from dqaf_tui.commands.common import (
    add_assessing_options,
    discover_all,
    session_from_args,
)
from dqaf_tui.errors import DqafError
from dqaf_tui.report import Assessment, ReadFailure


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analyze", help="assess episodes and print their reports",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", type=Path, metavar="PATH",
                   help="episode folder, folder of episodes, LeRobot dataset or .mcap file")
    p.add_argument("--json", action="store_true", help="one JSON report per line on stdout")
    p.add_argument("--out", type=Path, metavar="DIR", help="write <episode-id>.json files here")
    add_assessing_options(p)
    p.set_defaults(run=run)


def assess_all(args: argparse.Namespace) -> Iterator[Assessment | ReadFailure]:
    """Assess every episode under the given paths, in input order."""
    from dqaf_tui.analysis.pipeline import assess

    session = session_from_args(args)
    for handle in discover_all(args.paths, session):
        try:
            task, source = session.task_for(handle.path)
            episode = handle.load()
            yield assess(episode, task, session.backends_for(task), session.context(source))
        except DqafError as e:
            yield ReadFailure(episode={"id": handle.id, "path": str(handle.path)}, error=str(e))


def run(args: argparse.Namespace) -> int:
    from dqaf_tui.commands.progress import ProgressReporter
    from dqaf_tui.commands.summary import print_summary

    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    results: list[Assessment | ReadFailure] = []
    written: set[str] = set()
    failures = 0
    with ProgressReporter(enabled=sys.stderr.isatty()) as progress:
        for res in assess_all(args):
            results.append(res)
            ident = res.episode.id if isinstance(res, Assessment) else res.episode["id"]
            if isinstance(res, ReadFailure):
                failures += 1
                progress.warn(f"{ident}: {res.error}")
            progress.advance(ident)
            line = orjson.dumps(res.model_dump(mode="json"))
            if args.json:
                sys.stdout.buffer.write(line + b"\n")
                sys.stdout.flush()
            if args.out is not None:
                name = ident if ident not in written else f"{ident}-{len(written)}"
                written.add(name)
                (args.out / f"{name}.json").write_bytes(
                    orjson.dumps(res.model_dump(mode="json"), option=orjson.OPT_INDENT_2))
    if not args.json:
        print_summary(results)
    return 1 if failures else 0
