"""The ``dqaf-tui`` command: subcommands map to core calls, nothing else.

Every error the user can cause (bad paths, bad task files, bad recordings) ends as a
one-line message on stderr and an exit status, never a traceback: 2 for usage errors,
1 for failures.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from typing import NoReturn

from dqaf_tui import __version__, runtime
from dqaf_tui.errors import DqafError, UsageError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse exits 2 on usage errors: keep that
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


#: Every command: its name on the command line and the module of ``dqaf_tui.commands``
#: that adds its parser (``add_parser``) and runs it, in the order ``--help`` lists them.
#: ``study`` is the ``report`` command (Table I, learning curves): named apart from
#: ``dqaf_tui.report``, the assessment's schema.
COMMANDS: dict[str, str] = {"watch": "watch", "analyze": "analyze", "calibrate": "calibrate",
                            "simulate": "simulate", "doctor": "doctor", "report": "study",
                            "validate": "validate", "export": "export"}


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The parser of the ``dqaf-tui`` command line with the parsers of ``commands``
    (names of :data:`COMMANDS`; default: all of them).

    Only the modules of ``commands`` are imported: a command line whose command is
    known needs its own module, not every command's (their imports are most of the
    start-up time), and ``--version`` needs none."""
    import importlib

    parser = _Parser(prog="dqaf-tui", description="Episode quality assessment and feedback "
                     "for G1 teleoperation, at the station.")
    parser.add_argument("--version", action="version", version=f"dqaf-tui {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS if commands is None else commands:
        module = importlib.import_module(f"dqaf_tui.commands.{COMMANDS[name]}")
        module.add_parser(sub)
    return parser


def commands_needed(argv: Sequence[str]) -> list[str] | None:
    """The commands whose parsers ``argv`` needs: its command when it starts with one,
    none for ``--version`` alone first, else (help, a usage error) all (None)."""
    if argv and argv[0] in COMMANDS:
        return [argv[0]]
    if argv and argv[0] == "--version":
        return []
    return None


def program() -> NoReturn:
    """The ``dqaf-tui`` program (its console script, ``python -m dqaf_tui``): this
    process's command line, then the process exits with its status. An interrupt
    before the command runs (while its modules load) exits as one during it does, even
    one that Python could only print (``runtime.remember_interrupts``)."""
    runtime.remember_interrupts()
    try:
        status = main(exiting=True)
    except KeyboardInterrupt:
        print("dqaf-tui: interrupted", file=sys.stderr)
        status = 130
    runtime.exit_process(status)


def main(argv: Sequence[str] | None = None, *, exiting: bool = False) -> int:
    """Run one command line (default: this process's) and return its exit status.

    The interpreter settings the command changes (``dqaf_tui.runtime``) are restored
    when it returns, except with ``exiting`` (:func:`program`: the process ends then) a
    heap the command froze."""
    # Entered before anything imports numpy: its BLAS then starts on one thread.
    with runtime.cli_runtime(exiting=exiting):
        return _run(argv)


def _run(argv: Sequence[str] | None) -> int:
    # The collector is paused while the command's modules load and its parser is built
    # (``runtime.start_up_pause``): until the command runs, or, for one whose parser
    # says ``freezes_heap``, until it freezes the heap it has built.
    with runtime.start_up_pause():
        argv = list(sys.argv[1:] if argv is None else argv)
        parser = build_parser(commands_needed(argv))
        args = parser.parse_args(argv)
        if not getattr(args, "freezes_heap", False):
            runtime.end_start_up()
        if getattr(args, "exits_fast", False):
            runtime.allow_fast_exit()
        return _command(parser, args)


def _command(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """The parsed command run, its errors made one line and an exit status."""
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        runtime.check_interrupt()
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
