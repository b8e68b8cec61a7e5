"""The ``dqaf-tui`` command: subcommands map to core calls, nothing else.

Every error the user can cause (bad paths, bad task files, bad recordings) ends as a
one-line message on stderr and an exit status, never a traceback: 2 for usage errors,
1 for failures.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from dqaf_tui import __version__
from dqaf_tui.errors import DqafError, UsageError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 on usage errors: keep that
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from dqaf_tui.commands import (
        analyze,
        calibrate,
        doctor,
        export,
        report,
        simulate,
        validate,
        watch,
    )

    parser = _Parser(prog="dqaf-tui", description="Episode quality assessment and feedback "
                     "for G1 teleoperation, at the station.")
    parser.add_argument("--version", action="version", version=f"dqaf-tui {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in (watch, analyze, calibrate, simulate, doctor, report, validate, export):
        module.add_parser(sub)
    return parser


def _single_threaded_blas() -> None:
    """The analysis works on small arrays: a pool of BLAS threads spinning on every
    core gains nothing there and takes the CPU from the operator's screen (and from
    the worker processes of ``analyze``). Effective when called before numpy is first
    imported (``main`` does); a value the user set is kept."""
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def main(argv: Sequence[str] | None = None) -> int:
    _single_threaded_blas()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.run(args) or 0)
    except UsageError as e:
        print(f"dqaf-tui: error: {e}", file=sys.stderr)
        return 2
    except DqafError as e:
        print(f"dqaf-tui: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("dqaf-tui: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
