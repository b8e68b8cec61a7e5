"""``dqaf-tui analyze PATH...``: assess episodes and print their reports.

- ``--json``: one JSON report per line on stdout, one line per episode, in input
  order; an episode that cannot be read or assessed prints a line with ``"error"``.
- Without ``--json``: a table (episode, duration, score, verdict, errors, worst
  evidence). Progress and warnings go to stderr (a progress bar on a terminal).
- ``--out DIR``: also writes ``<episode-id>.json`` per episode, each whole or not at
  all (written under a hidden temporary name in DIR, then renamed).
- ``--episodes SPEC``: only these episodes of each LeRobot dataset PATH, by
  ``episode_index`` (``0-5,9``, ``6-``; ``dqaf_tui.sources.selection``); an index a
  dataset lacks, or a PATH that is not a dataset, is a usage error (exit status 2).
- ``--jobs N``: with ``--no-vlm``, episodes are assessed in N worker processes
  (forked after the task, its references and backends are prepared, so they are read
  once). Default: one per CPU (at most 8) for 8 or more episodes, else 1; always 1
  when a model server is used. Reading an xr_teleoperate episode is mostly JSON
  parsing, so a folder of many episodes is CPU-bound. The output is the same in any
  case, in input order.
- ``--executor ray [--ray-address ADDR]``: the chunks run as Ray tasks on the cluster
  at ADDR, else on a local Ray (``--jobs``: its CPUs); the same reports, in input
  order; needs the optional extra (``pip install -e '.[ray]'``). ``dqaf_tui.batch``.
- Episodes are taken in chunks of up to ``CHUNK``: read, then the episodes of one task
  assessed together (``assess_many``: the kinematic progress of all of them in one
  alignment pass), which gives the same reports as one at a time, faster.
- SIGTERM stops it as Ctrl-C does: workers stopped, no torn file; exit status 130.
- Exit status: 0 when every episode was assessed, 1 when one or more could not be.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import orjson

from dqaf_tui import runtime
from dqaf_tui.commands.common import (
    add_assessing_options,
    add_episodes_option,
    add_executor_option,
    add_follow_links_option,
    executor_of,
    session_from_args,
    sigterm_as_interrupt,
    write_atomic,
)
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.handles import discover_all
from dqaf_tui.report import Assessment, ReadFailure


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("analyze", help="assess episodes and print their reports",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", type=Path, metavar="PATH",
                   help="episode folder, folder of episodes, LeRobot dataset or .mcap file")
    p.add_argument("--json", action="store_true", help="one JSON report per line on stdout")
    p.add_argument("--out", type=Path, metavar="DIR", help="write <episode-id>.json files here")
    p.add_argument("--jobs", type=_jobs, default=0, metavar="N",
                   help="worker processes with --no-vlm (default: one per CPU for 8+ "
                        "episodes, else 1); with --executor ray: a local Ray's CPUs")
    add_assessing_options(p)
    add_episodes_option(p)
    add_executor_option(p)
    add_follow_links_option(p)
    # freezes_heap: the collector stays paused from start-up to that freeze; exits_fast:
    # its files are closed and its threads joined when it returns (cli, runtime)
    p.set_defaults(run=run, freezes_heap=True, exits_fast=True)


def _jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return n


def run(args: argparse.Namespace) -> int:
    with sigterm_as_interrupt():
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from dqaf_tui.commands.progress import ProgressReporter

    executor = executor_of(args)
    if args.out is not None:
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:  # under a file, a read-only folder: before any work
            raise UsageError(f"--out {args.out}: cannot make the folder "
                             f"({e.strerror or e})") from None
    results: list[Assessment | ReadFailure] = []
    written: set[str] = set()
    failures = 0
    session = session_from_args(args)
    handles = list(discover_all(args.paths, session, args.episodes,
                               follow_links=args.follow_links))
    # Everything alive now (modules, the task, the handles) lives until the end: the
    # garbage collector need not traverse it again on every collection, nor the
    # workers copy it (their copy-on-write pages stay shared). The collector, paused
    # since the start (``runtime.start_up_pause``), is on again from here.
    runtime.freeze_heap()
    # before the progress line: the workers fork without it
    assessed = executor.assess(session, handles)
    with ProgressReporter(enabled=sys.stderr.isatty()) as progress:
        for res in assessed:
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
                target = args.out / f"{name}.json"
                try:
                    write_atomic(target, orjson.dumps(res.model_dump(mode="json"),
                                                      option=orjson.OPT_INDENT_2))
                except OSError as e:  # read-only, full: the files so far stay whole
                    raise DqafError(f"cannot write {target}: {e.strerror or e}") from None
    for note in session.notes:
        print(f"warning: {note}", file=sys.stderr)
    if not args.json:
        from dqaf_tui.commands.summary import print_summary

        print_summary(results)
    return 1 if failures else 0
